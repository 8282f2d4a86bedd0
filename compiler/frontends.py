"""Front ends plug in through a small protocol and an explicit registry.

A front end is a package (``compiler/ddc``, ``compiler/rddl``) that exposes
one :class:`FrontEnd`: its name, the file extensions and content it
recognises, the dataclass of its options (the CLI makes flags of them, see
:mod:`symbio.options`) and one ``compile`` that returns a :class:`Compiled`,
the same shape for every language. A new input language is one package and
one line in :func:`_builtin`; a test or a plugin can also call
:func:`register`.

The IR's own JSON form (``symbio compile -o``) is read by the front end
defined here, so a written model loads back through the same door.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Protocol

from ..errors import Location, ParseError, UsageError
from ..files import read_head, read_input
from .ir.model import Model


@dataclass(frozen=True)
class Compiled:
    """A compiled model with what the compiler noticed on the way."""

    model: Model
    language: str
    timings: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()     # skipped directives, Python-grounded clauses, ... (--verbose)
    warnings: tuple[str, ...] = ()  # likely mistakes in the domain (always shown)


class FrontEnd(Protocol):
    """What a language declares to the registry."""

    name: str                       # "ddc": what Compiled.language says
    title: str                      # one line for listings and help sections
    extensions: tuple[str, ...]     # ".pl", ...: lower case, with the dot
    options: type                   # a frozen dataclass of symbio.options fields
    takes_instance: bool            # RDDL: a domain file and an instance file

    def recognises(self, head: str) -> bool:
        """Whether the first 4 KiB of a file with an unknown extension look like this language."""

    def compile(self, path: str, instance: str | None, options) -> Compiled:
        """The model of ``path`` (and ``instance``), not yet validated; ``options`` is an ``options`` instance."""


class IrFrontEnd:
    """The IR's exact JSON form, as ``symbio compile -o`` writes it."""

    name = "ir"
    title = "symbio's IR as JSON (symbio compile -o)"
    extensions = (".json",)
    takes_instance = False

    @dataclass(frozen=True)
    class options:  # noqa: N801 - the protocol's attribute name
        """The IR takes no options."""

    def recognises(self, head: str) -> bool:
        return head.lstrip().startswith("{") and '"symbio-ir"' in head

    def compile(self, path: str, instance: str | None, options) -> Compiled:
        from .timers import phase
        from .ir.json_form import loads

        timings: dict[str, float] = {}
        with phase(timings, "read"):
            model = loads(read_text(path), path)
        return Compiled(model, self.name, timings)


def _builtin() -> dict[str, FrontEnd]:
    from .ddc import FRONT_END as ddc
    from .rddl import FRONT_END as rddl

    return {"ddc": ddc, "rddl": rddl, "ir": IrFrontEnd()}


_REGISTRY: dict[str, FrontEnd] = {}


def registry() -> dict[str, FrontEnd]:
    """Every known front end by name, in registration order."""
    if not _REGISTRY:
        _REGISTRY.update(_builtin())
    return _REGISTRY


def register(front_end: FrontEnd) -> None:
    """Add (or replace) a front end; its options become ``symbio compile`` flags."""
    registry()[front_end.name] = front_end


def unregister(name: str) -> None:
    registry().pop(name, None)


def get(name: str) -> FrontEnd:
    try:
        return registry()[name]
    except KeyError:
        raise UsageError(f"unknown language {name!r}; known languages: {known_languages()}") from None


def known_languages() -> str:
    return "; ".join(f"{fe.name} ({', '.join(fe.extensions)}: {fe.title})" for fe in registry().values())


def detect(path: str) -> FrontEnd:
    """The front end of a file: by its extension, else by its content."""
    ext = os.path.splitext(path)[1].lower()
    for fe in registry().values():
        if ext in fe.extensions:
            return fe
    try:
        head = read_head(path, 4096).decode("utf-8", errors="replace")
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    for fe in registry().values():
        if fe.recognises(head):
            return fe
    shown = f"extension {ext!r}" if ext else "no extension"
    raise UsageError(f"{path}: {shown} and no known language recognises its text; known languages: "
                     f"{known_languages()}")


def read_text(path: str) -> str:
    """A model file's text; unreadable, not a regular file, too large or not UTF-8: the user's error, located.

    Universal newlines, as ``open()`` in text mode would read it.
    """
    try:
        data = read_input(path)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start]
        line = before.count(b"\n") + 1
        col = len(before[before.rfind(b"\n") + 1:].decode("utf-8", errors="replace")) + 1
        raise ParseError(f"not UTF-8 text ({exc.reason})", Location(path, line, col)) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")
