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
from ...errors import SymbioError
from ..ir.model import Invariant, RewardTerm
from .fold import as_const_number, mk_or, number
from .grounded import Grounded
from .order import Order


@dataclass(frozen=True, slots=True)
class RewardPart:
    """The reward terms and the termination condition, in the variables' new order."""

    terms: tuple[RewardTerm, ...]
    terminal: Expr
    terminal_source: object = None          # the first termination condition's Location
    invariants: tuple[Invariant, ...] = ()  # the state-invariants (for ``symbio check``)
    notes: tuple[str, ...] = ()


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
    formulas = d.terminals + ((A.Formula(inst.terminate_when, inst.location),) if inst.terminate_when else ())
    invariants, notes = state_invariants(d, low, order)
    return RewardPart(renumbered, terminal, formulas[0].location if formulas else None, invariants, notes)


def state_invariants(d: A.DomainAST, low, order: Order) -> tuple[tuple[Invariant, ...], tuple[str, ...]]:
    """The domain's state-invariants on the current state, for ``symbio check`` (the MDP ignores them).

    One that cannot be lowered (it reads an action, say) is left out with a
    note: an invariant never stops a domain from compiling.
    """
    out, notes = [], []
    for f in d.invariants:
        try:
            with low.grounding("a state-invariant", f.location):
                e = low.lower(f.expr, {})
        except SymbioError as exc:
            notes.append(f"{f.location}: the state-invariant is not checked: {exc.message}")
            continue
        if any(r.layer is not Layer.CUR for r in refs(e)):
            notes.append(f"{f.location}: the state-invariant reads more than the state; it is not checked")
            continue
        out.append(Invariant(order.renumber(e), f.location))
    return tuple(out), tuple(notes)
