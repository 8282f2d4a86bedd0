"""The compiler: domain text in, validated grounded MDP (:mod:`.ir`) out.

One module per phase. :func:`compile_file` picks the front end by the file's
language (DDC ``.pl``, RDDL ``.rddl``, or the IR's own ``.json``), runs its
phases in order with the options passed in explicitly, and validates the
result; every phase is timed for ``symbio compile --timings``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from ..errors import Location, ParseError, UsageError
from .ir.model import Model
from .timers import phase
from .ir.validate import validate

LANGUAGES = ("ddc", "rddl", "ir")
_EXTENSIONS = {".pl": "ddc", ".ddc": "ddc", ".pro": "ddc", ".rddl": "rddl", ".json": "ir"}


@dataclass(frozen=True)
class CompileOptions:
    """Everything a front end may be asked; each reads only what it needs."""

    observations: str | None = None    # DDC: observation file for the root state
    reward_mode: str | None = None     # DDC: "first_match" (HYPE, default) or "additive"
    persistence: bool = False          # RDDL: generate frame axioms for missing cpfs
    max_joint_actions: int = 16384     # RDDL: guard on the joint action space
    max_lifted_outcomes: int = 4096    # RDDL: guard on the outcomes of random sub-expressions of one cpf
    max_int_values: int = 10_000       # RDDL: guard on the values of one integer fluent
    frame_axioms: bool = True          # DDC: generate frame axioms (False: HYPE's undefined everywhere)
    grounder: str = "asp"              # DDC: "asp" (clingo, Python where ASP cannot) or "python"
    verbose: bool = False


@dataclass(frozen=True)
class Compiled:
    """A compiled model with what the compiler noticed on the way."""

    model: Model
    language: str
    timings: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()     # skipped directives, Python-grounded clauses, ... (--verbose)
    warnings: tuple[str, ...] = ()  # likely mistakes in the domain (always shown)


def detect_language(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext in _EXTENSIONS:
        return _EXTENSIONS[ext]
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    stripped = head.lstrip()
    if stripped.startswith("{") and '"symbio-ir"' in head:
        return "ir"
    if "domain " in head and "{" in head and ("pvariables" in head or "requirements" in head):
        return "rddl"
    return "ddc"


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text ({exc.reason})", Location(path)) from None


def compile_file(path: str, instance: str | None = None, options: CompileOptions = CompileOptions()) -> Compiled:
    """Compile one domain (and RDDL instance) file to a validated model."""
    language = detect_language(path)
    timings: dict[str, float] = {}
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    if language == "ir":
        if instance is not None:
            raise UsageError("an IR file takes no instance file")
        from .ir.json_form import loads

        with phase(timings, "read"):
            model = loads(_read_text(path), path)
    elif language == "ddc":
        from .ddc.frontend import compile_ddc

        model, notes, warnings = compile_ddc(path, options, timings)
    else:
        from .rddl.frontend import compile_rddl

        model, notes = compile_rddl(path, instance, options, timings)
    with phase(timings, "validate"):
        validate(model)
    return Compiled(model, language, timings, tuple(notes), tuple(warnings))
