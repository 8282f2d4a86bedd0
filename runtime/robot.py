"""The robot file: the domains of a robot's hierarchy and how control passes between them.

A robot file is TOML (``domains/robot.toml`` is the seed paper's robot)::

    start = "wandering"                  # the domain the robot starts in

    [domains.wandering]
    model = "ddc/wandering.pl"           # paths are relative to the robot file
    start = "ddc/scenarios/wandering_1.pl"   # DDC: observations; RDDL: the instance
    backend = "vi"                       # any registered backend
    settings = { episodes = 300 }        # that backend's options (and horizon, discount)

    [domains.mission]
    model = "ddc/mission.pl"
    start = "ddc/scenarios/mission_kitchen_1.pl"

    [[handover]]                         # checked after every step, in file order
    from = "wandering"
    to = "mission"
    when = { mission = "want(P, O)" }    # state variable = pattern; capitals bind
    set = { goal = "want(P, O)" }        # the new domain's variables, from the bindings

    [[handover]]
    from = "mission"
    to = "wandering"                     # no `when`: when the mission's state is terminal

A variable's name may be a pattern too (``"mission(P)" = "true"``: some
``mission(...)`` variable is true, and ``P`` is its argument); the patterns
are :mod:`.patterns`. At a hand-over the new domain starts from its
``start``, overridden by every state variable both domains have (same name:
the robot is where it was) and then by ``set``. A mistake in the file is a
ParseError or UsageError at its ``file:line:col``.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass

from ..errors import Location, ParseError, UsageError
from ..files import read_input
from .patterns import parse_pattern, variables
from .tomlkeys import KeyLocator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


@dataclass(frozen=True)
class DomainSpec:
    """One domain of the hierarchy."""

    name: str
    model: str                       # absolute path
    start: str | None                # DDC observations / RDDL instance (absolute), or None
    backend: str
    settings: tuple[tuple[str, object], ...]
    location: Location               # of the domain's table
    settings_location: Location | None = None


@dataclass(frozen=True)
class Entry:
    """``variable = "pattern"`` of a hand-over's ``when`` or ``set``, read."""

    name_text: str
    pattern_text: str
    name: object                     # the variable's name as a pattern (:mod:`.patterns`)
    pattern: object
    location: Location


@dataclass(frozen=True)
class Handover:
    """Control passes from one domain to another when a condition holds."""

    source: str
    target: str
    when: tuple[tuple[str, str], ...]   # (variable, pattern); empty: when the state is terminal
    set: tuple[tuple[str, str], ...]    # (variable, pattern) of the target domain
    location: Location
    when_entries: tuple[Entry, ...] = ()
    set_entries: tuple[Entry, ...] = ()


@dataclass(frozen=True)
class RobotSpec:
    """A robot file, read and checked: its domains and hand-overs."""

    path: str
    start: str
    domains: tuple[DomainSpec, ...]
    handovers: tuple[Handover, ...]

    def domain(self, name: str) -> DomainSpec:
        for d in self.domains:
            if d.name == name:
                return d
        raise UsageError(f"the robot file has no domain {name!r}")


_AT = re.compile(r"\(at line (\d+), column (\d+)\)")


def read_robot(path: str) -> RobotSpec:
    """The robot file at ``path``, checked."""
    try:
        raw = read_input(path)  # a regular file, at most symbio.files.MAX_INPUT_BYTES
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text ({exc.reason})", Location(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ParseError(_AT.sub("", str(exc)).replace("(at end of document)", "at the end of the file").strip(),
                         _decode_location(path, text, str(exc))) from None
    return _check(path, text, data)


def _decode_location(path: str, text: str, message: str) -> Location:
    m = _AT.search(message)
    if m:
        return Location(path, int(m.group(1)), int(m.group(2)))
    if "end of document" in message:
        lines = text.splitlines() or [""]
        return Location(path, len(lines), len(lines[-1]) + 1)
    return Location(path)


def _check(path: str, text: str, data: dict) -> RobotSpec:
    at = KeyLocator(path, text)
    base = os.path.dirname(os.path.abspath(path))

    def need(table: dict, key: str, kind, where: tuple):
        if key not in table:
            raise ParseError(f"missing {key!r}" + (f" in {_dotted(where)}" if where else ""), at.of(*where))
        value = table[key]
        if not isinstance(value, kind):
            raise ParseError(f"{key!r} must be {_kind(kind)}", at.of(*where, key))
        return value

    unknown = sorted(set(data) - {"start", "domains", "handover"})
    if unknown:
        raise ParseError(f"unknown key {unknown[0]!r} (expected start, domains, handover)", at.of(unknown[0]))
    domains = [_domain(name, d, base, at, need) for name, d in need(data, "domains", dict, ()).items()]
    names = [d.name for d in domains]
    if not names:
        raise ParseError("the robot has no domains", at.of("domains"))
    start = data.get("start", names[0])
    if start not in names:
        raise ParseError(f"start {start!r} is not a domain (domains: {', '.join(names)})", at.of("start"))
    raw = data.get("handover", [])
    if not isinstance(raw, list):
        raise ParseError("'handover' must be an array of tables ([[handover]])", at.of("handover"))
    handovers = [_handover(i, h, names, at, need) for i, h in enumerate(raw)]
    return RobotSpec(os.path.abspath(path), start, tuple(domains), tuple(handovers))


def _domain(name: str, d, base: str, at: KeyLocator, need) -> DomainSpec:
    where = ("domains", name)
    if not isinstance(d, dict):
        raise ParseError(f"domains.{name} must be a table", at.of(*where))
    extra = sorted(set(d) - {"model", "start", "backend", "settings"})
    if extra:
        raise ParseError(f"unknown key {extra[0]!r} in domains.{name}"
                         " (expected model, start, backend, settings)", at.of(*where, extra[0]))
    model = os.path.join(base, need(d, "model", str, where))
    if not os.path.isfile(model):
        raise UsageError(f"domains.{name}.model: no such file {model}", at.of(*where, "model"))
    start = d.get("start")
    if start is not None:
        if not isinstance(start, str):
            raise ParseError("'start' must be a path", at.of(*where, "start"))
        start = os.path.join(base, start)
        if not os.path.isfile(start):
            raise UsageError(f"domains.{name}.start: no such file {start}", at.of(*where, "start"))
    backend = d.get("backend", "vi")
    if not isinstance(backend, str):
        raise ParseError("'backend' must be a name", at.of(*where, "backend"))
    from ..backends import get_backend
    from ..errors import SymbioError

    try:
        get_backend(backend)
    except SymbioError as err:
        raise UsageError(err.message, at.of(*where, "backend")) from None
    settings = d.get("settings", {})
    if not isinstance(settings, dict):
        raise ParseError("'settings' must be a table", at.of(*where, "settings"))
    return DomainSpec(name, model, start, backend, tuple(sorted(settings.items())), at.of(*where),
                      at.of(*where, "settings"))


def _handover(i: int, h, names: list[str], at: KeyLocator, need) -> Handover:
    where = ("handover", i)
    if not isinstance(h, dict):
        raise ParseError("each handover must be a table", at.of(*where))
    extra = sorted(set(h) - {"from", "to", "when", "set"})
    if extra:
        raise ParseError(f"unknown key {extra[0]!r} in a handover (expected from, to, when, set)",
                         at.of(*where, extra[0]))
    source = need(h, "from", str, where)
    target = need(h, "to", str, where)
    for key, value in (("from", source), ("to", target)):
        if value not in names:
            raise ParseError(f"{key} {value!r} is not a domain (domains: {', '.join(names)})", at.of(*where, key))
    entries = {}
    for key in ("when", "set"):
        table = h.get(key, {})
        if not isinstance(table, dict):
            raise ParseError(f"'{key}' must be a table of variable = \"pattern\"", at.of(*where, key))
        read = []
        for name, pattern in table.items():
            loc = at.of(*where, key, name)
            if not isinstance(pattern, str):
                raise ParseError(f"{key}.{name}: the pattern must be a string (\"{pattern}\")", loc)
            read.append(Entry(name, pattern, parse_pattern(name, loc), parse_pattern(pattern, loc), loc))
        entries[key] = tuple(read)
    bound = set().union(*(variables(e.name) | variables(e.pattern) for e in entries["when"]))
    for e in entries["set"]:
        loose = sorted((variables(e.name) | variables(e.pattern)) - bound)
        if loose:
            raise ParseError(f"set.{e.name_text}: {loose[0]} is not bound by the hand-over's 'when'", e.location)
    return Handover(source, target, tuple((e.name_text, e.pattern_text) for e in entries["when"]),
                    tuple((e.name_text, e.pattern_text) for e in entries["set"]), at.of(*where, "from"),
                    entries["when"], entries["set"])


def _dotted(where: tuple) -> str:
    return ".".join(str(k) for k in where if not isinstance(k, int)) or "the file"


def _kind(kind) -> str:
    return {str: "a string", dict: "a table", list: "an array"}.get(kind, kind.__name__)
