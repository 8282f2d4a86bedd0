"""The ``ground`` phase: an RDDL program to its universe and the tools that lower its formulas.

:func:`ground` builds the :class:`~.ground.Universe` of the instance (types,
objects, non-fluent values, ground variables), a :class:`~.ground.Lowerer`
for its deterministic formulas and a :class:`~.lift.Lifter` for its random
ones, and says in notes what of the domain an MDP leaves aside.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import ast as A
from .ground import Lowerer, Universe
from .lift import Lifter


@dataclass(frozen=True, slots=True)
class Grounded:
    """What grounding fixes: the universe, and the lowerer and lifter every later phase lowers with.

    The lowerer and lifter are tools, not values: they cache what they have
    grounded (inlined intermediates, aggregates), which is why one pair
    serves the whole compilation.
    """

    universe: Universe
    lowerer: Lowerer
    lifter: Lifter
    notes: tuple[str, ...]


def ground(program: A.RDDLProgram, max_lifted_outcomes: int) -> Grounded:
    """Ground ``program``; ``max_lifted_outcomes`` bounds the joint outcomes of one cpf's randomness."""
    universe = Universe(program)
    lowerer = Lowerer(universe)
    lifter = Lifter(lowerer, max_lifted_outcomes)
    notes = []
    d = program.domain
    if d.invariants:
        notes.append(f"{len(d.invariants)} state invariant(s) are assumptions about the states, not checked")
    observ = [pv.name for pv in d.pvariables if pv.kind == "observ-fluent"]
    if observ:
        notes.append(f"observ-fluents ({', '.join(observ)}) and their cpfs are left out: an MDP is"
                     " fully observed")
    if universe.inline:
        notes.append(f"real-valued intermediate fluents ({', '.join(sorted(universe.inline))}) are inlined"
                     " where they are read")
    return Grounded(universe, lowerer, lifter, tuple(notes))
