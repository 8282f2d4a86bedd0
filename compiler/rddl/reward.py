"""The ``reward`` phase: additive reward terms and the termination condition.

RDDL's reward is one expression; the IR's additive reward is a list of
(condition, value) terms, so the reward is split at its top-level sums
(:meth:`~.lift.Lifter.reward_terms`) and its constant terms are gathered
into one. Termination (the domain's ``termination`` block and the instance's
``terminate-when``) is one condition on the current state.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import ast as A
from ..ir.expr import FALSE, TRUE, Expr, Layer, refs
from ..ir.model import RewardTerm
from .fold import as_const_number, mk_or, number
from .grounded import Grounded
from .order import Order


@dataclass(frozen=True, slots=True)
class RewardPart:
    """The reward terms and the termination condition, in the variables' new order."""

    terms: tuple[RewardTerm, ...]
    terminal: Expr


def reward_and_termination(program: A.RDDLProgram, grounded: Grounded, order: Order) -> RewardPart:
    """The additive reward terms of ``program`` and when its episodes end."""
    d, inst = program.domain, program.instance
    low = grounded.lowerer
    terms: list[RewardTerm] = []
    if d.reward is not None:
        with low.grounding("the reward", d.reward_location):
            terms = grounded.lifter.reward_terms(d.reward, {})
    constant = sum(float(as_const_number(t.value)) for t in terms
                   if t.condition == TRUE and as_const_number(t.value) is not None)
    terms = [t for t in terms if not (t.condition == TRUE and as_const_number(t.value) is not None)]
    if constant:
        terms.append(RewardTerm(TRUE, number(constant), d.reward_location))
    renumbered = tuple(RewardTerm(order.renumber(t.condition), order.renumber(t.value), t.source) for t in terms)
    conditions = []
    for f in d.terminals + ((A.Formula(inst.terminate_when, inst.location),) if inst.terminate_when else ()):
        with low.grounding("the termination condition", f.location):
            e = low.lower(f.expr, {})
            if any(r.layer is not Layer.CUR for r in refs(e)):
                low.fail("a termination condition reads the current state only")
        conditions.append(e)
    terminal = order.renumber(mk_or(*conditions)) if conditions else FALSE
    return RewardPart(renumbered, terminal)
