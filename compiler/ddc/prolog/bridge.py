"""The bridge between Prolog terms and IR values.

The front end reads and solves Prolog terms (:mod:`.terms`), the IR speaks
values (:mod:`symbio.compiler.ir.values`): an atom is a ``str``, a number an
``int`` or ``float``, a compound a :class:`~symbio.compiler.ir.values.Compound`.
Strings become ``str`` too, so the bridge is one-way for them. These three
functions are the only crossings.
"""

from __future__ import annotations

from ....errors import GroundingError, Location
from ...ir.values import Compound, Value
from .terms import NOWHERE, Atom, Number, String, Struct, Term, Var, location


def to_value(t: Term) -> Value:
    """A ground syntax term as an IR value (atoms become ``str``)."""
    if isinstance(t, Atom):
        return t.name
    if isinstance(t, Number):
        return t.value
    if isinstance(t, String):
        return t.value
    if isinstance(t, Struct):
        return Compound(t.functor, tuple(to_value(a) for a in t.args))
    raise GroundingError(f"variable {t} is not bound to a value", location(t))


def instantiate(t: Term, binding) -> Value:
    """``t`` with its variables replaced through ``binding(name) -> Value``, as a Value."""
    if isinstance(t, Atom):
        return t.name
    if isinstance(t, Var):
        return binding(t.name)
    if isinstance(t, Struct):
        return Compound(t.functor, tuple(instantiate(a, binding) for a in t.args))
    if isinstance(t, (Number, String)):
        return t.value
    raise GroundingError(f"cannot instantiate {t!r}")


def from_value(v: Value, loc: Location = NOWHERE) -> Term:
    """An IR value as a ground term located at ``loc`` (``True``/``False`` become atoms)."""
    if isinstance(v, Compound):
        return Struct(v.functor, tuple(from_value(a, loc) for a in v.args), loc)
    if isinstance(v, bool):
        return Atom("true" if v else "false", loc)
    if isinstance(v, (int, float)):
        return Number(v, loc)
    return Atom(v, loc)
