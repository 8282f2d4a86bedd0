"""Value patterns of a robot file: ``want(P, O)``, ``(none, none)``, ``@robert``, ``true``, ``P``.

A pattern is a term: a capitalised name or ``_`` is a variable (it binds to
any value; ``_`` binds nothing), a number is a number, ``true``/``false``
match RDDL's booleans (and DDC's atoms of those names), ``(a, b)`` is
Prolog's tuple ``','(a, b)``, and anything else is an atom or a compound
``name(arg, ...)`` matching a value of the same shape. A hand-over's
variable names are patterns too: ``mission(P)`` names every ``mission(...)``
variable and binds ``P`` to the argument of the one that matches.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..compiler.ir.values import Compound, tuple_term
from ..errors import Location, ParseError

_TOKEN = re.compile(r"\s*(?:(?P<name>@?[A-Za-z_][A-Za-z0-9_\-]*|-?\d+(?:\.\d+)?|'[^']*')|(?P<punct>[(),]))")


@dataclass(frozen=True)
class PVar:
    """A pattern variable (``P``, ``_``)."""

    name: str


def parse_pattern(text: str, where: Location | None = None):
    """The pattern of ``text``; a ParseError at ``where`` if it is not one."""
    pos, tokens = 0, []
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if not m:
            raise ParseError(f"cannot read the pattern {text!r} at {text[pos:].strip()!r}", where)
        tokens.append(m.group("name") or m.group("punct"))
        pos = m.end()
    if not tokens:
        raise ParseError("an empty pattern", where)
    term, rest = _term(tokens, 0, text, where)
    if rest != len(tokens):
        raise ParseError(f"cannot read the pattern {text!r}: unexpected {tokens[rest]!r}", where)
    return term


def _term(tokens, i, text, where):
    if i >= len(tokens):
        raise ParseError(f"cannot read the pattern {text!r}: it ends too early", where)
    tok = tokens[i]
    if tok == "(":  # a parenthesised term or a tuple
        items, j = _arguments(tokens, i + 1, text, where)
        return tuple_term(*items), j
    if tok in "),":
        raise ParseError(f"cannot read the pattern {text!r}: unexpected {tok!r}", where)
    if re.fullmatch(r"-?\d+", tok):
        return int(tok), i + 1
    if re.fullmatch(r"-?\d+\.\d+", tok):
        return float(tok), i + 1
    if tok.startswith("'"):
        return tok[1:-1], i + 1
    if tok[0].isupper() or tok[0] == "_":
        return PVar(tok), i + 1
    if i + 1 < len(tokens) and tokens[i + 1] == "(":
        args, j = _arguments(tokens, i + 2, text, where)
        return Compound(tok, tuple(args)), j
    return tok, i + 1


def _arguments(tokens, j, text, where):
    """Comma-separated terms up to the closing parenthesis; (terms, index after it)."""
    items = []
    while True:
        item, j = _term(tokens, j, text, where)
        items.append(item)
        if j < len(tokens) and tokens[j] == ",":
            j += 1
            continue
        if j < len(tokens) and tokens[j] == ")":
            return items, j + 1
        raise ParseError(f"cannot read the pattern {text!r}: ')' expected", where)


def variables(pattern) -> set[str]:
    """The names of the variables ``pattern`` binds (``_`` binds none)."""
    if isinstance(pattern, PVar):
        return set() if pattern.name == "_" else {pattern.name}
    if isinstance(pattern, Compound):
        return set().union(*(variables(a) for a in pattern.args))
    return set()


def matches(pattern, value, bindings: dict) -> bool:
    """Whether ``value`` matches ``pattern``; variables bind in ``bindings`` (undone on failure)."""
    saved = dict(bindings)
    ok = _match(pattern, value, bindings)
    if not ok:
        bindings.clear()
        bindings.update(saved)
    return ok


def _match(p, v, b: dict) -> bool:
    if isinstance(p, PVar):
        if p.name == "_":
            return True
        if p.name in b:
            return same_value(b[p.name], v)
        b[p.name] = v
        return True
    if isinstance(v, bool):
        return p == ("true" if v else "false")
    if isinstance(p, Compound):
        return (isinstance(v, Compound) and v.functor == p.functor and len(v.args) == len(p.args)
                and all(_match(a, x, b) for a, x in zip(p.args, v.args)))
    return same_value(p, v)


def same_value(a, b) -> bool:
    """Equal values; a boolean equals only a boolean (Python's ``True == 1`` would say otherwise)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    return a == b


def bind(pattern, bindings: dict, language: str):
    """The value ``pattern`` stands for once its variables are bound."""
    if isinstance(pattern, PVar):
        if pattern.name not in bindings:
            raise ParseError(f"the pattern variable {pattern.name} is not bound by the hand-over's 'when'")
        return bindings[pattern.name]
    if isinstance(pattern, Compound):
        return Compound(pattern.functor, tuple(bind(a, bindings, language) for a in pattern.args))
    if language == "rddl" and pattern in ("true", "false"):
        return pattern == "true"
    return pattern


def match_state(entries, state) -> dict | None:
    """Bindings under which every (name pattern, value pattern) entry holds in ``state``, or None.

    ``state`` maps variable names to values; an entry holds when some
    variable whose name matches its name pattern has a value matching its
    pattern. Entries are tried in order, backtracking over the variables a
    name pattern matches (``"mission(P)" = "true"`` then ``wants = "P"``).
    An undefined variable (DDC's UNDEF) matches nothing.
    """
    from ..compiler.ir.model import UNDEF

    items = [(name, value) for name, value in state.items() if value is not UNDEF]

    def solve(i: int, bindings: dict):
        if i == len(entries):
            return bindings
        name_pattern, value_pattern = entries[i]
        for name, value in items:
            trial = dict(bindings)
            if _match(name_pattern, name, trial) and _match(value_pattern, value, trial):
                found = solve(i + 1, trial)
                if found is not None:
                    return found
        return None

    return solve(0, {})
