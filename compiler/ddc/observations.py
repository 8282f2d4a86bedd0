"""Observation files: what the robot saw, as (key, value) pairs of Prolog terms.

Three formats, told apart by their content:

* ``list`` — HYPE's call form, a Prolog list of ``observation(K) ~= V`` items
  (``[observation(recv) ~= (none, none), ...]``); the brackets and the final
  period are optional, and a bare ``K ~= V`` item is accepted too;
* ``lines`` — ``key: value`` lines as a robot's log writes them
  (``camera_tracker(mbot): sofa``); blank lines and ``#``/``%`` comment lines
  are ignored; the line splits at its first top-level ``:`` followed by a
  space, else at its first top-level ``:`` (so ``a:b: c`` has key ``a:b``);
* ``json`` — an object whose keys and string values are Prolog term text
  (``{"recv": "(none, none)"}``); numbers and booleans may be JSON literals.

Every error is a ParseError at file:line:col (for JSON, the key's place); a
key given twice is an error that names both lines.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

from ...errors import Location, ParseError, UsageError
from .prolog.bridge import from_value
from .prolog.lexer import EOF, ERR, KIND, LAYOUT, NAME, PUNCT, QUOTED, START, STOP, VALUE, tokenize
from .prolog.operators import OperatorTable
from .prolog.reader import read_source, read_term
from .prolog.terms import NOWHERE, Atom, Number, String, Struct, Term, Var, list_items, to_text
from ..ir.values import MAX_INT_DIGITS, allow_int_digits
from ..ir.json_form import MAX_JSON_DEPTH, too_deep_at

FORMATS = ("list", "lines", "json")


@dataclass(frozen=True, slots=True)
class Observation:
    """One observed value: ``key`` (e.g. ``camera_tracker(mbot)``) and ``value`` (``sofa``)."""

    key: Term
    value: Term
    loc: Location = field(default=NOWHERE, compare=False)


def read_observations(path: str, ops: OperatorTable | None = None) -> tuple[Observation, ...]:
    """The observations in the file at ``path``, in file order."""
    try:
        text = read_source(path)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    return parse_observations(text, path, ops)


def parse_observations(text: str, file: str = "<observations>",
                       ops: OperatorTable | None = None) -> tuple[Observation, ...]:
    """:func:`read_observations` on text."""
    if text.startswith("\ufeff"):
        text = " " + text[1:]
    ops = ops or OperatorTable.ddc()
    fmt = detect_format(text)
    if fmt == "json":
        observations = _read_json(text, file, ops)
    elif fmt == "list":
        observations = _read_list(_blank_hash_comments(text), file, ops)
    else:
        observations = _read_lines(text, file, ops)
    _check_duplicates(observations)
    return tuple(observations)


_COMMENT_LINE = re.compile(r"^[ \t]*#[^\n]*", re.MULTILINE)


def _significant_lines(text: str):
    for line in text.splitlines():
        stripped = line.strip()
        if stripped and not stripped.startswith(("#", "%")):
            yield stripped


def detect_format(text: str) -> str:
    """``json`` when the text starts with ``{``, ``list`` when it starts with ``[`` or its first
    line holds ``~=``, else ``lines``."""
    first = next(_significant_lines(text), "")
    if first.startswith("{"):
        return "json"
    if first.startswith("[") or "~=" in first:
        return "list"
    return "lines"


def _blank_hash_comments(text: str) -> str:
    """``#`` comment lines as blanks of the same length, so positions stay put."""
    return _COMMENT_LINE.sub(lambda m: " " * len(m.group()), text)


# ---------------------------------------------------------------------------
# HYPE's list form

def _read_list(text: str, file: str, ops: OperatorTable) -> list[Observation]:
    if not any(True for _ in _significant_lines(text)):
        return []
    term = read_term(text, file, ops)
    if isinstance(term, Struct) and term.functor == "." and term.arity == 2 or term == Atom("[]"):
        items, tail = list_items(term)
        if tail != Atom("[]"):
            raise ParseError(f"the observation list has a tail `{to_text(tail)}`; write a proper list", tail.loc)
    else:
        items = []
        while isinstance(term, Struct) and term.functor == "," and term.arity == 2:
            items.append(term.args[0])
            term = term.args[1]
        items.append(term)
    out = []
    for item in items:
        if not (isinstance(item, Struct) and item.functor == "~=" and item.arity == 2):
            raise ParseError(f"expected `observation(Key) ~= Value`, found `{to_text(item)}`", item.loc)
        key, value = item.args
        if isinstance(key, Struct) and key.functor == "observation" and key.arity == 1:
            key = key.args[0]
        out.append(Observation(key, value, item.loc))
    return out


# ---------------------------------------------------------------------------
# key: value lines

def _read_lines(text: str, file: str, ops: OperatorTable) -> list[Observation]:
    out = []
    offset = 0
    for raw in text.splitlines(keepends=True):
        start, stop = offset, offset + len(raw.rstrip("\r\n"))
        offset += len(raw)
        line = text[start:stop]
        stripped = line.strip()
        if not stripped or stripped.startswith(("#", "%")):
            continue
        colon = _split_colon(text, file, start, stop)
        line_loc = Location(file, *_line_col(text, start + len(line) - len(line.lstrip())))
        if colon is None:
            raise ParseError("expected `key: value`", line_loc)
        colon_start, colon_stop = colon
        if not text[start:colon_start].strip():
            raise ParseError("missing key before `:`", line_loc)
        if not text[colon_stop:stop].strip():
            raise ParseError("missing value after `:`", Location(file, *_line_col(text, colon_start)))
        key = read_term(text, file, ops, start, colon_start)
        value = read_term(text, file, ops, colon_stop, stop)
        out.append(Observation(key, value, key.loc))
    return out


def _split_colon(text: str, file: str, start: int, stop: int) -> tuple[int, int] | None:
    """The span of the ``:`` a ``key: value`` line splits at, or None.

    Only a ``:`` outside brackets and quotes counts (the tokenizer sees quoted
    text whole); the first followed by layout wins, else the first.
    """
    depth = 0
    first = None
    tokens = tokenize(text, file, start, stop)
    for i, tok in enumerate(tokens):
        kind, value = tok[KIND], tok[VALUE]
        if kind == ERR:
            if first is not None:
                return first
            raise value
        if kind == EOF:
            break
        if kind == PUNCT:
            if value in "([{":
                depth += 1
            elif value in ")]}":
                depth -= 1
        elif kind == NAME and value == ":" and not tok[QUOTED] and depth == 0:
            span = (tok[START], tok[STOP])
            if tokens[i + 1][LAYOUT] and tokens[i + 1][KIND] != EOF:
                return span
            if first is None:
                first = span
    return first


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


# ---------------------------------------------------------------------------
# JSON

_WS = re.compile(r"[ \t\r\n]*")


class _BadNumber(Exception):
    """A JSON number symbio does not read (the message says why)."""


def _json_int(digits: str) -> int:
    if not allow_int_digits(len(digits)):
        raise _BadNumber(f"an integer of {len(digits)} digits (symbio reads up to {MAX_INT_DIGITS})")
    return int(digits)


def _json_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _BadNumber(f"the number {text} is out of the float range")
    return value


def _json_constant(name: str):
    raise _BadNumber(f"{name} is not a number JSON allows")


def _read_json(text: str, file: str, ops: OperatorTable) -> list[Observation]:
    decoder = json.JSONDecoder(parse_int=_json_int, parse_float=_json_float, parse_constant=_json_constant)

    def fail(message: str, pos: int):
        return ParseError(message, Location(file, *_line_col(text, pos)))

    def skip(pos: int) -> int:
        return _WS.match(text, pos).end()

    def decode(pos: int):
        try:
            return decoder.raw_decode(text, pos)
        except json.JSONDecodeError as exc:
            raise ParseError(f"invalid JSON: {exc.msg}", Location(file, exc.lineno, exc.colno)) from None
        except _BadNumber as exc:
            raise fail(f"invalid JSON: {exc}", pos) from None

    deep = too_deep_at(text)
    if deep is not None:
        raise fail(f"JSON nested too deeply: more than {MAX_JSON_DEPTH:,} levels; symbio reads up to {MAX_JSON_DEPTH:,}",
                   deep)
    pos = skip(0)
    if not text.startswith("{", pos):
        raise fail("a JSON observation file must hold one object", pos)
    pos = skip(pos + 1)
    out = []
    if text.startswith("}", pos):
        pos += 1
    else:
        while True:
            if not text.startswith('"', pos):
                raise fail("invalid JSON: expected a string key", pos)
            key_pos = pos
            key_text, pos = decode(pos)
            key = _json_term(key_text, text, key_pos, pos, file, ops)
            pos = skip(pos)
            if not text.startswith(":", pos):
                raise fail("invalid JSON: expected `:` after the key", pos)
            pos = skip(pos + 1)
            value_pos = pos
            value, pos = decode(pos)
            out.append(Observation(key, _json_value(value, text, value_pos, pos, file, ops, key_pos), key.loc))
            pos = skip(pos)
            if text.startswith(",", pos):
                pos = skip(pos + 1)
                continue
            if text.startswith("}", pos):
                pos += 1
                break
            raise fail("invalid JSON: expected `,` or `}`", pos)
    pos = skip(pos)
    if pos != len(text):
        raise fail("unexpected text after the JSON object", pos)
    return out


def _json_value(value, text: str, start: int, stop: int, file: str, ops: OperatorTable, key_pos: int) -> Term:
    loc = Location(file, *_line_col(text, start))
    if isinstance(value, (bool, int, float)):   # JSON's own scalars are IR values
        return from_value(value, loc)
    if isinstance(value, str):
        return _json_term(value, text, start, stop, file, ops)
    raise ParseError("an observed value must be a string of Prolog term text, a number or a boolean",
                     Location(file, *_line_col(text, key_pos)))


def _json_term(decoded: str, text: str, start: int, stop: int, file: str, ops: OperatorTable) -> Term:
    """The Prolog term a JSON string at ``text[start:stop]`` (quotes included) holds.

    Without JSON escapes the term is read in place, so its locations are the
    file's; otherwise the decoded text is read and located at the string.
    """
    if text[start + 1:stop - 1] == decoded:
        return read_term(text, file, ops, start + 1, stop - 1)
    loc = Location(file, *_line_col(text, start))
    try:
        term = read_term(decoded, file, ops)
    except ParseError as exc:
        raise ParseError(f"in the JSON string: {exc.message}", loc) from None
    return _relocate(term, loc)


def _relocate(term: Term, loc: Location) -> Term:
    """``term`` with every node located at ``loc``."""
    if isinstance(term, Struct):
        return Struct(term.functor, tuple(_relocate(a, loc) for a in term.args), loc)
    if isinstance(term, Atom):
        return Atom(term.name, loc)
    if isinstance(term, Var):
        return Var(term.name, loc)
    if isinstance(term, Number):
        return Number(term.value, loc)
    if isinstance(term, String):
        return String(term.value, loc)
    return term


# ---------------------------------------------------------------------------

def _check_duplicates(observations: list[Observation]) -> None:
    seen: dict[Term, Observation] = {}
    for obs in observations:
        first = seen.get(obs.key)
        if first is not None:
            raise ParseError(f"duplicate observation `{to_text(obs.key)}` on lines {first.loc.line} "
                             f"and {obs.loc.line}", obs.loc)
        seen[obs.key] = obs


def observations_text(observations, leave_out=()) -> str:
    """``observations`` as ``key: value`` lines (the ``lines`` format), less those at the locations
    ``leave_out`` (``symbio check`` reports an unread observation, then checks with the others)."""
    skip = set(leave_out)
    return "".join(f"{to_text(o.key)}: {to_text(o.value)}\n" for o in observations if o.loc not in skip)
