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

At a hand-over the new domain starts from its ``start``, overridden by every
state variable both domains have (same name: the robot is where it was) and
then by ``set``. A mistake in the file is a ParseError or UsageError at its
``file:line:col``.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass

from ..errors import Location, ParseError, UsageError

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
    location: Location


@dataclass(frozen=True)
class Handover:
    """Control passes from one domain to another when a condition holds."""

    source: str
    target: str
    when: tuple[tuple[str, str], ...]   # (variable, pattern); empty: when the state is terminal
    set: tuple[tuple[str, str], ...]    # (variable, pattern) of the target domain
    location: Location


@dataclass(frozen=True)
class RobotSpec:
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
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ParseError(f"not UTF-8 text ({exc.reason})", Location(path)) from None
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        m = _AT.search(message)
        loc = Location(path, int(m.group(1)), int(m.group(2))) if m else Location(path)
        raise ParseError(_AT.sub("", message).strip(), loc) from None
    return _check(path, text, data)


class _Locator:
    """Lines of keys and table headers in the TOML text (TOML values keep no positions)."""

    def __init__(self, path: str, text: str):
        self.path = path
        self.lines = text.splitlines()

    def of(self, *keys: str, index: int | None = None) -> Location:
        """The line of the last key under the header of the others (best effort)."""
        start = 0
        if len(keys) > 1 or index is not None:
            header = ".".join(keys[:-1]) if index is None else keys[0]
            seen = -1
            for i, line in enumerate(self.lines):
                s = line.strip()
                if s in (f"[{header}]", f"[[{header}]]"):
                    seen += 1
                    if index is None or seen == index:
                        start = i
                        break
        key = keys[-1] if index is None or len(keys) > 1 else None
        if key:
            pattern = re.compile(rf"^\s*\"?{re.escape(key)}\"?\s*=")
            for i in range(start, len(self.lines)):
                if pattern.match(self.lines[i]):
                    return Location(self.path, i + 1, self.lines[i].index(key) + 1 if key in self.lines[i] else 1)
        return Location(self.path, start + 1, 1)


def _check(path: str, text: str, data: dict) -> RobotSpec:
    at = _Locator(path, text)
    base = os.path.dirname(os.path.abspath(path))

    def need(table: dict, key: str, kind, where: tuple[str, ...], index=None):
        if key not in table:
            raise ParseError(f"missing {key!r}", at.of(*where, index=index) if where else Location(path, 1, 1))
        value = table[key]
        if not isinstance(value, kind):
            raise ParseError(f"{key!r} must be {_kind(kind)}", at.of(*where, key, index=index))
        return value

    unknown = sorted(set(data) - {"start", "domains", "handover"})
    if unknown:
        raise ParseError(f"unknown key {unknown[0]!r} (expected start, domains, handover)", at.of(unknown[0]))
    domains_table = need(data, "domains", dict, ())
    domains = []
    for name, d in domains_table.items():
        where = ("domains", name)
        if not isinstance(d, dict):
            raise ParseError(f"domains.{name} must be a table", at.of("domains", name))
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
        settings = d.get("settings", {})
        if not isinstance(settings, dict):
            raise ParseError("'settings' must be a table", at.of(*where, "settings"))
        domains.append(DomainSpec(name, model, start, backend, tuple(sorted(settings.items())), at.of(*where)))
    names = [d.name for d in domains]
    if not names:
        raise ParseError("the robot has no domains", at.of("domains"))
    start = data.get("start", names[0])
    if start not in names:
        raise ParseError(f"start {start!r} is not a domain (domains: {', '.join(names)})", at.of("start"))
    handovers = []
    raw = data.get("handover", [])
    if not isinstance(raw, list):
        raise ParseError("'handover' must be an array of tables ([[handover]])", at.of("handover"))
    for i, h in enumerate(raw):
        where = ("handover",)
        if not isinstance(h, dict):
            raise ParseError("each handover must be a table", at.of("handover", index=i))
        extra = sorted(set(h) - {"from", "to", "when", "set"})
        if extra:
            raise ParseError(f"unknown key {extra[0]!r} in a handover (expected from, to, when, set)",
                             at.of(*where, extra[0], index=i))
        source = need(h, "from", str, where, i)
        target = need(h, "to", str, where, i)
        for key, value in (("from", source), ("to", target)):
            if value not in names:
                raise ParseError(f"{key} {value!r} is not a domain (domains: {', '.join(names)})",
                                 at.of(*where, key, index=i))
        pairs = {}
        for key in ("when", "set"):
            table = h.get(key, {})
            if not isinstance(table, dict) or not all(isinstance(v, str) for v in table.values()):
                raise ParseError(f"'{key}' must be a table of variable = \"pattern\"", at.of(*where, key, index=i))
            pairs[key] = tuple(table.items())
        handovers.append(Handover(source, target, pairs["when"], pairs["set"], at.of(*where, "from", index=i)))
    return RobotSpec(os.path.abspath(path), start, tuple(domains), tuple(handovers))


def _kind(kind) -> str:
    return {str: "a string", dict: "a table", list: "an array"}.get(kind, kind.__name__)
