"""The ``cpfs`` phase: every ground cpf to a decision list with finite outcomes.

Each ground intermediate and state fluent's cpf becomes, through the
:class:`~.lift.Lifter`, a decision list of (condition, mixture) pairs, a
mixture being the (probability, value) branches of what the cpf draws. RDDL
needs a cpf for every state fluent; with ``RddlOptions.persistence`` a state
fluent without one gets a generated frame axiom instead (its entry is
``None``), and a note names those fluents.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import GroundingError, Location
from ..ir.expr import Expr, Layer
from .ground import GroundFluent
from .grounded import Grounded

Branch = tuple[Expr, Expr]
"""One branch of a mixture: (probability, value), both deterministic expressions."""


@dataclass(frozen=True, slots=True)
class CpfRules:
    """The decision list of one ground cpf: (condition, mixture) pairs, the last condition true."""

    rules: tuple[tuple[Expr, tuple[Branch, ...]], ...]
    location: Location | None


@dataclass(frozen=True, slots=True)
class Cpfs:
    """The decision lists of the ground intermediate and state fluents, in the universe's order.

    ``state_rules[i]`` is ``None`` when state fluent ``i`` has no cpf and keeps
    its value by a generated frame axiom.
    """

    interm_rules: tuple[CpfRules, ...]
    state_rules: tuple[CpfRules | None, ...]
    notes: tuple[str, ...]


def lift_cpfs(grounded: Grounded, persistence: bool) -> Cpfs:
    """The decision lists of every cpf; ``persistence`` lets a state fluent go without one."""
    u = grounded.universe
    interm_rules = []
    for g in u.interm:
        got = _rules_of(grounded, g, Layer.INTERM)
        if got is None:
            raise GroundingError(f"the intermediate fluent {g.name} has no cpf", g.decl.location)
        interm_rules.append(got)
    state_rules = []
    missing = []
    for g in u.state:
        got = _rules_of(grounded, g, Layer.CUR)
        if got is None:
            if not persistence:
                raise GroundingError(
                    f"the state fluent {g.name} has no cpf; RDDL needs one for every state fluent"
                    " (--persistence lets a fluent without a cpf keep its value)", g.decl.location)
            missing.append(g.name)
        state_rules.append(got)
    notes = []
    if missing:
        names = sorted(set(missing))
        notes.append(f"generated frame axioms (keep the value) for the state fluents without a cpf:"
                     f" {', '.join(names)}")
    return Cpfs(tuple(interm_rules), tuple(state_rules), tuple(notes))


def _rules_of(grounded: Grounded, g: GroundFluent, layer: Layer) -> CpfRules | None:
    """The decision list of ``g``'s cpf (``None`` when it has none)."""
    cpf = grounded.universe.cpfs.get(g.name)
    if cpf is None:
        return None
    shown = f"{g}'" if layer is Layer.CUR else str(g)
    env = dict(zip(cpf.params, g.args))
    with grounded.lowerer.grounding(f"the cpf of {shown}", cpf.location):
        rules = grounded.lifter.rules(cpf.expr, env)
    return CpfRules(tuple((c, tuple(m)) for c, m in rules), cpf.location)
