"""Value patterns of a robot file: ``want(P, O)``, ``@robert``, ``true``, ``P``.

A pattern is a term: a capitalised name or ``_`` is a variable (it binds to
any value; ``_`` binds nothing), a number is a number, ``true``/``false``
match RDDL's booleans, and anything else is an atom or a compound
``name(arg, ...)`` matching a value of the same shape.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..compiler.ir.values import Compound
from ..errors import Location, ParseError

_TOKEN = re.compile(r"\s*(?:(?P<name>@?[A-Za-z_][A-Za-z0-9_\-]*|-?\d+(?:\.\d+)?|'[^']*')|(?P<punct>[(),]))")


@dataclass(frozen=True)
class PVar:
    name: str


def parse_pattern(text: str, where: Location | None = None):
    """The pattern of ``text``; a ParseError at ``where`` if it is not one."""
    pos, tokens = 0, []
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if not m:
            raise ParseError(f"cannot read the pattern {text!r} at {text[pos:]!r}", where)
        tokens.append(m.group("name") or m.group("punct"))
        pos = m.end()
    if not tokens:
        raise ParseError("an empty pattern", where)
    term, rest = _term(tokens, 0, text, where)
    if rest != len(tokens):
        raise ParseError(f"cannot read the pattern {text!r}: unexpected {tokens[rest]!r}", where)
    return term


def _term(tokens, i, text, where):
    tok = tokens[i]
    if tok in "(),":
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
        args, j = [], i + 2
        while True:
            arg, j = _term(tokens, j, text, where)
            args.append(arg)
            if j < len(tokens) and tokens[j] == ",":
                j += 1
                continue
            if j < len(tokens) and tokens[j] == ")":
                return Compound(tok, tuple(args)), j + 1
            raise ParseError(f"cannot read the pattern {text!r}: ')' expected", where)
    return tok, i + 1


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
            return b[p.name] == v
        b[p.name] = v
        return True
    if isinstance(v, bool):
        return p == ("true" if v else "false")
    if isinstance(p, Compound):
        return (isinstance(v, Compound) and v.functor == p.functor and len(v.args) == len(p.args)
                and all(_match(a, x, b) for a, x in zip(p.args, v.args)))
    if isinstance(p, (int, float)) and isinstance(v, (int, float)):
        return p == v
    return p == v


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
