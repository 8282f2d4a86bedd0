"""Frame axioms for DDC: what a variable does when none of its rules matches.

DDC has no implicit persistence, so HYPE domains write, for every action and
every variable the action leaves alone, ``x:t+1 ~ val(V) := x:t ~= V, ...``.
symbio generates the default instead (DDC.md section 5):

* a state variable keeps its value (``PERSIST``, a generated frame axiom);
* a per-step variable (``h:t ~ D``) is undefined, as in HYPE, unless the
  domain declares a default value for it:
  ``:- symbio_default(effect_navigate(_), none).``
* ``:- symbio_undefined(Pattern).`` switches matching state variables back to
  HYPE's undefined semantics, and ``DdcOptions.frame_axioms = False``
  (``--no-frame-axioms``) does so for every variable.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import GroundingError, Location
from .prolog.bridge import from_value, to_value
from .prolog.engine import Env, unify
from ..ir.model import Default, DefaultKind
from .prolog.terms import Term, to_text
from ..ir.values import Value


@dataclass(frozen=True)
class FrameDeclarations:
    """The domain's ``symbio_default/2`` and ``symbio_undefined/1`` declarations."""

    defaults: tuple[tuple[Term, Term, Location], ...] = ()   # (pattern, value, loc)
    undefined: tuple[tuple[Term, Location], ...] = ()        # (pattern, loc)
    generate: bool = True


def _matches(pattern: Term, var: Value) -> bool:
    return unify(pattern, from_value(var), Env())


def default_for(var: Value, per_step: bool, decl: FrameDeclarations, var_loc: Location | None) -> Default:
    """The default of one ground variable."""
    for pattern, value, loc in decl.defaults:
        if _matches(pattern, var):
            env = Env()
            unify(pattern, from_value(var), env)
            v = env.resolve(value)
            try:
                return Default(DefaultKind.VALUE, to_value(v), generated=True, source=loc)
            except GroundingError:
                raise GroundingError(f"the default value {to_text(v)} of symbio_default is not ground", loc) from None
    for pattern, loc in decl.undefined:
        if _matches(pattern, var):
            return Default(DefaultKind.UNDEF, source=loc)
    if per_step or not decl.generate:
        return Default(DefaultKind.UNDEF, source=var_loc)
    return Default(DefaultKind.PERSIST, generated=True, source=var_loc)
