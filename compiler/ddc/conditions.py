"""The IR condition of a ground DDC instance, for one layout of the variables.

An instance's path (the literals its body solution used) becomes a
conjunction: value tests compare a variable's layer (``x:t`` reads the state
or an intermediate, ``x:t+1`` a next-state value decided earlier), action
tests compare the action, observation tests hold at the real step only, and
negations are grounded over the reachable values and become ``Not(Or(...))``.
The refs use the indices of a :class:`Layout`; a new layout needs a new
:class:`Conditions`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from ...errors import GroundingError, Location
from .dist import distribution
from .ground import Instance, PythonGrounder, Reach, literal_terms
from .prolog.bridge import to_value
from .prolog.engine import Env
from .prolog.terms import Var, to_text
from .rules import T, ActionTest, Negation, ObsTest, StaticGoal, ValueTest, Wanted, literals, term_variables
from ..ir.expr import FALSE, TRUE, Cmp, Const, Expr, Layer, Not, Ref, conj, disj
from ..ir.model import Categorical, Outcome
from ..ir.values import Value, format_value

ObservationRead = tuple[Value, Value]  # (key, value) of an observation a root condition tests


@dataclass(frozen=True)
class Layout:
    """Where each state variable, intermediate and action sits: the indices refs use."""

    state: Mapping[Value, int]
    interm: Mapping[Value, int]
    actions: Mapping[Value, int]

    @classmethod
    def of(cls, state_vars, interm_vars, actions) -> "Layout":
        def index(values):
            return MappingProxyType({v: i for i, v in enumerate(values)})

        return cls(index(state_vars), index(interm_vars), index(actions))


class Conditions:
    """Lowers instance paths to IR expressions under one layout.

    ``domains`` are the variables' value tuples: a test for a value outside its
    variable's domain is FALSE. Grounded negations are remembered (many
    instances share one instantiation of a negation); that memo is only valid
    for this layout.
    """

    def __init__(self, layout: Layout, domains: Mapping[Value, tuple], py: PythonGrounder, reach: Reach):
        self.layout = layout
        self.domains = domains
        self.py = py
        self.reach = reach
        self._negations: dict = {}       # (id(lit), root, bound free variables) -> (expr, reads)
        self._negation_free: dict = {}   # id(lit) -> the negation's variable names

    def step(self, inst: Instance) -> Expr | None:
        """The condition of ``inst`` at an ordinary step; None when it can never apply there."""
        return self._path(inst.path, inst, False)[0]

    def root(self, inst: Instance) -> tuple[Expr | None, tuple[ObservationRead, ...]]:
        """The condition of ``inst`` at the real step, and the observations it tests."""
        return self._path(inst.path, inst, True)

    def _path(self, path, inst, root: bool) -> tuple[Expr | None, tuple[ObservationRead, ...]]:
        parts, reads = [], ()
        for lit in path:
            c, r = self._literal(lit, inst, root)
            if c is None:
                return None, reads
            parts.append(c)
            if r:
                reads += r
        return conj(*parts), reads

    def _literal(self, lit, inst, root: bool) -> tuple[Expr | None, tuple[ObservationRead, ...]]:
        """``inst`` grounds terms: an Instance, or a live Env (inside negations)."""
        if isinstance(lit, (StaticGoal, Wanted)):
            return TRUE, ()
        ground = inst.value_of if isinstance(inst, Instance) else (lambda t: to_value(inst.resolve(t)))
        env = inst.env if isinstance(inst, Instance) else inst
        if isinstance(lit, ValueTest):
            var = ground(lit.var)
            value = ground(lit.value)
            ref = self._ref(var, lit.time, root, lit.loc)
            if ref is None:
                return FALSE, ()
            return (Cmp("==", ref, Const(value)) if value in self.domains[var] else FALSE), ()
        if isinstance(lit, ActionTest):
            if root:
                return FALSE, ()
            action = ground(lit.action)
            return (Cmp("==", Ref(Layer.ACTION, 0), Const(action)) if action in self.layout.actions else FALSE), ()
        if isinstance(lit, ObsTest):
            if not root:
                return None, ()
            return TRUE, ((ground(lit.key), ground(lit.value)),)
        if isinstance(lit, Negation):
            return self._negation(lit, env, root)
        raise GroundingError(f"internal: cannot lower {lit!r}", lit.loc)

    def _negation(self, lit: Negation, env: Env, root: bool) -> tuple[Expr, tuple[ObservationRead, ...]]:
        free = self._negation_vars(lit)
        key = (id(lit), root, tuple(to_text(env.resolve(Var(v))) for v in free))
        hit = self._negations.get(key)
        if hit is not None:
            return hit
        inner, reads = [], ()
        bound = {v: env.resolve(Var(v)) for v in free}
        outer = Env({v: t for v, t in bound.items() if not (isinstance(t, Var) and t.name == v)})
        for env2, _rank, path2 in self.py.solutions(lit.body, outer, self.reach):
            c, r = self._path(path2, env2, root)
            reads += r
            if c is not None and c != FALSE:
                inner.append(c)
                if c == TRUE:
                    break
        out = (Not(disj(*inner)) if inner else TRUE), reads
        self._negations[key] = out
        return out

    def _negation_vars(self, lit: Negation) -> tuple[str, ...]:
        hit = self._negation_free.get(id(lit))
        if hit is None:
            names: dict = {}
            for inner in literals(lit.body):
                for t in literal_terms(inner):
                    term_variables(t, names)
            hit = self._negation_free[id(lit)] = tuple(names)
        return hit

    def _ref(self, var: Value, time: str, root: bool, loc: Location) -> Ref | None:
        state, interm = self.layout.state, self.layout.interm
        if time == T:
            if root:
                return None  # the real step has no previous state
            if var in state:
                return Ref(Layer.CUR, state[var])
            if var in interm:
                return Ref(Layer.INTERM, interm[var])
            return None
        if var in state:
            return Ref(Layer.NEXT, state[var])
        if var in interm:
            raise GroundingError(f"{format_value(var)}:t+1 is read, but it is a per-step variable of step t", loc)
        return None


def categorical(inst: Instance) -> Categorical:
    """The IR distribution of a NEXT/STEP/PRIOR instance."""
    pairs = distribution(inst.resolve(inst.rule.dist), inst.rule)
    return Categorical(tuple(Outcome(Const(p), Const(v)) for p, v in pairs))
