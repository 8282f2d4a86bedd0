"""The IR's JSON form: ``symbio compile -o model.json``, ``symbio solve model.json``.

The form round-trips exactly (``from_json(to_json(m)) == m``, locations
included) and is byte-for-byte deterministic. Expressions are compact arrays:
``["const", v]``, ``["ref", "cur", i]``, ``["cmp", "==", a, b]``,
``["and", [...]]``, ``["call", "exp", [...]]``, ``["ite", c, a, b]``, ...;
values are JSON scalars, compounds ``{"f": functor, "a": [args]}``, and an
undefined initial value is ``null``.
"""

from __future__ import annotations

import json
import re

from ...errors import Location, ModelError
from .expr import (
    LAYER_BY_NAME,
    LAYER_NAMES,
    And,
    Arith,
    Call,
    Cmp,
    Const,
    Defined,
    Expr,
    Ite,
    Neg,
    Not,
    Or,
    Ref,
)
from .model import (
    CPD,
    UNDEF,
    Action,
    Categorical,
    Default,
    DefaultKind,
    InitialState,
    Model,
    Outcome,
    Reward,
    RewardMode,
    RewardTerm,
    Rule,
    Variable,
    VarType,
)
from .values import MAX_INT_DIGITS, allow_int_digits, value_from_json, value_to_json

FORMAT = "symbio-ir"
VERSION = 1


# --- expressions -------------------------------------------------------------


def expr_to_json(e: Expr):
    if isinstance(e, Const):
        return ["const", value_to_json(e.value)]
    if isinstance(e, Ref):
        return ["ref", LAYER_NAMES[e.layer], e.index]
    if isinstance(e, Cmp):
        return ["cmp", e.op, expr_to_json(e.left), expr_to_json(e.right)]
    if isinstance(e, And):
        return ["and", [expr_to_json(a) for a in e.args]]
    if isinstance(e, Or):
        return ["or", [expr_to_json(a) for a in e.args]]
    if isinstance(e, Not):
        return ["not", expr_to_json(e.arg)]
    if isinstance(e, Defined):
        return ["defined", expr_to_json(e.ref)]
    if isinstance(e, Arith):
        return ["arith", e.op, [expr_to_json(a) for a in e.args]]
    if isinstance(e, Neg):
        return ["neg", expr_to_json(e.arg)]
    if isinstance(e, Call):
        return ["call", e.fn, [expr_to_json(a) for a in e.args]]
    if isinstance(e, Ite):
        return ["ite", expr_to_json(e.cond), expr_to_json(e.then_), expr_to_json(e.else_)]
    raise TypeError(f"not an expression: {e!r}")


def expr_from_json(d) -> Expr:
    try:
        tag = d[0]
        if tag == "const":
            return Const(value_from_json(d[1]))
        if tag == "ref":
            return Ref(LAYER_BY_NAME[d[1]], int(d[2]))
        if tag == "cmp":
            return Cmp(d[1], expr_from_json(d[2]), expr_from_json(d[3]))
        if tag == "and":
            return And(tuple(expr_from_json(a) for a in d[1]))
        if tag == "or":
            return Or(tuple(expr_from_json(a) for a in d[1]))
        if tag == "not":
            return Not(expr_from_json(d[1]))
        if tag == "defined":
            ref = expr_from_json(d[1])
            if not isinstance(ref, Ref):
                raise ValueError("defined needs a ref")
            return Defined(ref)
        if tag == "arith":
            return Arith(d[1], tuple(expr_from_json(a) for a in d[2]))
        if tag == "neg":
            return Neg(expr_from_json(d[1]))
        if tag == "call":
            return Call(d[1], tuple(expr_from_json(a) for a in d[2]))
        if tag == "ite":
            return Ite(expr_from_json(d[1]), expr_from_json(d[2]), expr_from_json(d[3]))
    except (IndexError, KeyError, TypeError, ValueError, OverflowError) as exc:
        raise ModelError(f"malformed expression {json.dumps(d)[:80]}: {exc}") from None
    raise ModelError(f"unknown expression tag {tag!r}")


# --- model parts -------------------------------------------------------------


def _loc(loc: Location | None):
    return None if loc is None else loc.to_json()


def _var_to_json(v: Variable):
    return {
        "name": value_to_json(v.name),
        "type": v.type.value,
        "domain": [value_to_json(x) for x in v.domain],
        "source": _loc(v.source),
    }


def _var_from_json(d) -> Variable:
    return Variable(
        value_from_json(d["name"]),
        tuple(value_from_json(x) for x in d["domain"]),
        VarType(d["type"]),
        Location.from_json(d.get("source")),
    )


def _dist_to_json(c: Categorical):
    return [[expr_to_json(o.prob), expr_to_json(o.value)] for o in c.outcomes]


def _dist_from_json(d) -> Categorical:
    return Categorical(tuple(Outcome(expr_from_json(p), expr_from_json(v)) for p, v in d))


def _cpd_to_json(c: CPD):
    default = {"kind": c.default.kind.value, "generated": c.default.generated, "source": _loc(c.default.source)}
    if c.default.kind is DefaultKind.VALUE:
        default["value"] = value_to_json(c.default.value)
    return {
        "rules": [
            {"if": expr_to_json(r.condition), "dist": _dist_to_json(r.dist), "source": _loc(r.source)}
            for r in c.rules
        ],
        "default": default,
    }


def _cpd_from_json(d) -> CPD:
    dd = d["default"]
    kind = DefaultKind(dd["kind"])
    default = Default(
        kind,
        value_from_json(dd["value"]) if kind is DefaultKind.VALUE else None,
        bool(dd.get("generated", False)),
        Location.from_json(dd.get("source")),
    )
    rules = tuple(
        Rule(expr_from_json(r["if"]), _dist_from_json(r["dist"]), Location.from_json(r.get("source")))
        for r in d["rules"]
    )
    return CPD(rules, default)


def _reward_to_json(r: Reward):
    return {
        "mode": r.mode.value,
        "terms": [
            {"if": expr_to_json(t.condition), "value": expr_to_json(t.value), "source": _loc(t.source)}
            for t in r.terms
        ],
    }


def _reward_from_json(d) -> Reward:
    return Reward(
        RewardMode(d["mode"]),
        tuple(
            RewardTerm(expr_from_json(t["if"]), expr_from_json(t["value"]), Location.from_json(t.get("source")))
            for t in d["terms"]
        ),
    )


def _init_value_to_json(v):
    return None if v is UNDEF else value_to_json(v)


def _init_value_from_json(v):
    return UNDEF if v is None else value_from_json(v)


def to_json(model: Model) -> dict:
    """The JSON-ready dict of ``model`` (see the module docstring)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": model.name,
        "language": model.language,
        "sources": list(model.sources),
        "discount": model.discount,
        "horizon": model.horizon,
        "max_value": model.max_value,
        "state_vars": [_var_to_json(v) for v in model.state_vars],
        "interm_vars": [_var_to_json(v) for v in model.interm_vars],
        "action_vars": [_var_to_json(v) for v in model.action_vars],
        "actions": [
            {
                "label": value_to_json(a.label),
                "assignment": list(a.assignment),
                "precondition": expr_to_json(a.precondition),
                "source": _loc(a.source),
            }
            for a in model.actions
        ],
        "interm_cpds": [_cpd_to_json(c) for c in model.interm_cpds],
        "next_cpds": [_cpd_to_json(c) for c in model.next_cpds],
        "reward": _reward_to_json(model.reward),
        "terminal": expr_to_json(model.terminal),
        "terminal_reward": _reward_to_json(model.terminal_reward),
        "initial": [
            {"prob": i.prob, "values": [_init_value_to_json(v) for v in i.values]} for i in model.initial
        ],
        "info": [[k, v] for k, v in model.info],
    }


def from_json(d: dict, source: str = "<json>") -> Model:
    """Rebuild a :class:`Model` from :func:`to_json`'s form."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise ModelError(f"not a symbio IR file (expected \"format\": \"{FORMAT}\")", Location(source))
    if d.get("version") != VERSION:
        raise ModelError(f"IR version {d.get('version')} is not supported (this symbio reads {VERSION})", Location(source))
    try:
        return Model(
            name=d["name"],
            language=d["language"],
            sources=tuple(d.get("sources", ())),
            discount=d["discount"],
            horizon=d["horizon"],
            max_value=d.get("max_value"),
            state_vars=tuple(_var_from_json(v) for v in d["state_vars"]),
            interm_vars=tuple(_var_from_json(v) for v in d.get("interm_vars", ())),
            action_vars=tuple(_var_from_json(v) for v in d["action_vars"]),
            actions=tuple(
                Action(
                    value_from_json(a["label"]),
                    tuple(int(x) for x in a["assignment"]),
                    expr_from_json(a["precondition"]),
                    Location.from_json(a.get("source")),
                )
                for a in d["actions"]
            ),
            interm_cpds=tuple(_cpd_from_json(c) for c in d.get("interm_cpds", ())),
            next_cpds=tuple(_cpd_from_json(c) for c in d["next_cpds"]),
            reward=_reward_from_json(d["reward"]),
            terminal=expr_from_json(d["terminal"]),
            terminal_reward=_reward_from_json(d["terminal_reward"]),
            initial=tuple(
                InitialState(i["prob"], tuple(_init_value_from_json(v) for v in i["values"])) for i in d["initial"]
            ),
            info=tuple((k, _freeze(v)) for k, v in d.get("info", ())),
        )
    except ModelError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as exc:
        raise ModelError(f"malformed IR file: {type(exc).__name__}: {exc}", Location(source)) from None


def _freeze(v):
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, dict):
        return tuple((k, _freeze(x)) for k, x in v.items())
    return v


def _thaw(v):
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v


def dumps(model: Model) -> str:
    """Deterministic text of the JSON form (one line per top-level entry)."""
    d = to_json(model)
    d["info"] = [[k, _thaw(v)] for k, v in model.info]
    parts = [f"{json.dumps(k)}: {json.dumps(v, separators=(',', ':'), allow_nan=False)}" for k, v in d.items()]
    return "{\n" + ",\n".join(parts) + "\n}\n"


MAX_JSON_DEPTH = 1000
"""How deep arrays and objects may nest in a JSON file symbio reads (IR, observations).

Python's decoder recurses once a level, and so do the walks over the
expressions it gives; a bound checked before decoding makes a document nested
100,000 deep a parse error at the bracket that goes too deep."""

_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]')


def too_deep_at(text: str, start: int = 0, limit: int = MAX_JSON_DEPTH) -> int | None:
    """The offset of the first bracket of ``text`` (from ``start``) nested deeper than ``limit``, or ``None``.

    Strings are skipped (a bracket in a string does not count); the text need
    not be valid JSON (the decoder reports what else is wrong).
    """
    if text.count("[", start) + text.count("{", start) <= limit:
        return None
    depth = 0
    for m in _JSON_TOKEN.finditer(text, start):
        c = m.group()
        if c == "[" or c == "{":
            depth += 1
            if depth > limit:
                return m.start()
        elif c == "]" or c == "}":
            depth -= 1
    return None


def line_col(text: str, pos: int) -> tuple[int, int]:
    """1-based line and column of offset ``pos`` in ``text``."""
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def loads(text: str, source: str = "<json>") -> Model:
    from ...errors import ParseError

    deep = too_deep_at(text)
    if deep is not None:
        raise ParseError(f"JSON nested too deeply: more than {MAX_JSON_DEPTH:,} levels; symbio reads up to "
                         f"{MAX_JSON_DEPTH:,}", Location(source, *line_col(text, deep)))
    try:
        d = json.loads(text, parse_constant=_constant, parse_int=_int)
    except json.JSONDecodeError as exc:
        raise ParseError(exc.msg, Location(source, exc.lineno, exc.colno)) from None
    except _BigInt as exc:  # more digits than symbio reads anywhere (MAX_INT_DIGITS)
        big = re.search(r"\d{%d,}" % (MAX_INT_DIGITS + 1), text)
        where = Location(source, *line_col(text, big.start())) if big else Location(source)
        raise ParseError(f"a number too large to read: {exc}", where) from None
    except RecursionError:
        raise ParseError("JSON nested too deeply to read", Location(source)) from None
    try:
        return from_json(d, source)
    except ModelError as err:
        if err.location is None:
            raise ModelError(err.message, Location(source), err.notes) from None
        raise
    except RecursionError:
        raise ModelError("an expression nested too deeply to read", Location(source)) from None


class _BigInt(ValueError):
    """An integer of more digits than symbio reads."""


def _int(digits: str) -> int:
    """An integer as the DDC reader takes them: up to MAX_INT_DIGITS digits, whatever Python's own limit is."""
    n = len(digits) - digits.startswith("-")
    if not allow_int_digits(n):
        raise _BigInt(f"an integer of {n} digits (symbio reads up to {MAX_INT_DIGITS:,})")
    return int(digits)


def _constant(name: str):
    """``NaN``, ``Infinity``, ``-Infinity`` (Python's extension): read as floats, as before; validation decides."""
    return float(name)
