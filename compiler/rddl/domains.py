"""Finite domains for integer fluents, derived soundly from the model.

A finite MDP needs every variable to have finitely many values; RDDL's ``int``
fluents declare none. For state and intermediate fluents the values are found
by a reachability fixpoint: start from the initial values, and repeatedly add
every value a cpf can produce from the values known so far, until nothing is
new. A rule is evaluated exactly, once per combination of the values of the
variables it reads (so ``if (x < 5) then x + 1 else x`` stops at 5), or by
sound bounds when there are too many combinations. When a fluent's values keep
growing past ``RddlOptions.max_int_values``, it is refused with a
:class:`~symbio.errors.GroundingError` naming it.

Integer action fluents take their range from bounds in the action
preconditions (``a >= 0 ^ a <= 3``).

The ``domains`` phase (:func:`find_domains`) gives every ground variable its
values this way, booleans and objects by their type, and with them the
initial state and the lowered preconditions (a :class:`Domains`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from ...errors import GroundingError, Location
from . import ast as A
from ..ir.expr import Cmp, Expr, Layer, Ref, refs
from ..ir.values import Value
from ..ir.bounds import bounds
from .cpfs import Cpfs
from .fold import as_const_number, conjuncts, evaluate
from .ground import PRIMITIVE, GroundFluent, Universe
from .grounded import Grounded

_ENUMERATION_LIMIT = 20_000
EXACT_INT = 2**53   # the model computes with floats: integers up to this stay exact


def _value_key(ref: Ref) -> tuple:
    return (Layer.CUR if ref.layer is Layer.NEXT else ref.layer, ref.index)


class IntDomains:
    """The fixpoint over integer state and intermediate fluents.

    ``rules[key]`` is the decision list of the variable ``key`` = (layer,
    index) as (condition, [(prob, value)]) pairs plus whether its default
    keeps the current value; ``fixed(key)`` gives the known domain of any
    non-integer variable.
    """

    def __init__(self, rules: dict, persist: dict, initial: dict, fixed, names: dict, max_values: int):
        self.rules = rules
        self.persist = persist
        self.fixed = fixed
        self.names = names
        self.max_values = max_values
        self.values: dict[tuple, set] = {key: set() for key in rules}
        for key, v in initial.items():
            self.values[key].add(v)
        self.origin = {key: set(vals) for key, vals in self.values.items()}

    def domain(self, key):
        if key in self.values:
            return self.values[key]
        return self.fixed(key)

    def solve(self) -> dict[tuple, tuple[int, ...]]:
        changed = True
        rounds = 0
        while changed:
            changed = False
            rounds += 1
            for key in self.rules:
                new = self._produce(key) - self.values[key]
                if new:
                    self.values[key] |= new
                    changed = True
                    if len(self.values[key]) > self.max_values:
                        self._refuse(key)
            if rounds > self.max_values + 2:
                self._refuse(max(self.rules, key=lambda k: len(self.values[k])))
        out = {}
        for key, vals in self.values.items():
            if not vals:
                raise GroundingError(f"the integer fluent {self.names[key][0]} never gets a value",
                                     self.names[key][1])
            out[key] = tuple(sorted(vals))
        return out

    def _refuse(self, key):
        name, location, _ = self.names[key]
        start = ", ".join(str(v) for v in sorted(self.origin[key])) or "none"
        shown = sorted(self.values[key])
        raise GroundingError(
            f"the integer fluent {name} is unbounded: from {start} its cpf reaches more than"
            f" {self.max_values} values ({shown[0]} .. {shown[-1]} so far); bound it in the domain"
            " (e.g. min[MAX, x + 1] or an if-guard), or use a bool/enum fluent",
            location,
        )

    def _produce(self, key) -> set:
        out = set()
        if self.persist[key]:
            out |= self.values[key]
        for cond, outcomes in self.rules[key]:
            for prob, value in outcomes:
                out |= self._values(cond, prob, value, key)
        return out

    def _values(self, cond: Expr, prob: Expr, value: Expr, key) -> set:
        c = as_const_number(value)
        if c is not None:
            return {self._integral(c, key)}
        read = sorted({_value_key(r) for e in (cond, prob, value) for r in refs(e)}, key=lambda k: (k[0], k[1]))
        domains = [sorted(self.domain(k), key=repr) for k in read]
        if any(not d for d in domains):
            return set()  # a variable without values yet: nothing to produce from it
        size = math.prod(len(d) for d in domains)
        if size > _ENUMERATION_LIMIT:
            return self._bounded(value, key)
        out = set()
        for combo in itertools.product(*domains):
            binding = {}
            for (layer, index), v in zip(read, combo):
                binding[Ref(layer, index)] = v
                if layer is Layer.CUR:
                    binding[Ref(Layer.NEXT, index)] = v
            if not evaluate(cond, binding) or evaluate(prob, binding) == 0:
                continue
            out.add(self._integral(evaluate(value, binding), key))
        return out

    def _bounded(self, value: Expr, key) -> set:
        def rb(ref):
            d = self.domain(_value_key(ref))
            nums = [float(x) for x in d if not isinstance(x, str)]
            if len(nums) != len(d):
                return frozenset(d)
            return (min(nums), max(nums))

        lo, hi = bounds(value, rb)
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > self.max_values:
            self._refuse(key)
        return set(range(math.ceil(lo), math.floor(hi) + 1))

    def _integral(self, v, key) -> int:
        if isinstance(v, bool):
            return int(v)
        if isinstance(v, float) and not v.is_integer():
            raise GroundingError(f"the integer fluent {self.names[key][0]} would take the non-integer value {v}",
                                 self.names[key][1])
        if not -EXACT_INT <= v <= EXACT_INT:   # also inf, and an int that keeps doubling
            name, _, location = self.names[key]   # at the cpf that computes it
            raise GroundingError(
                f"the integer fluent {name} would take the value {_short(v)}, beyond the integers symbio"
                f" computes exactly (|x| <= 2**53); bound it in the domain (e.g. min[MAX, ...] or an if-guard)",
                location)
        return int(v)


def _short(v) -> str:
    text = str(v)
    return text if len(text) <= 30 else f"{text[:12]}...({len(text)} digits)"


def action_int_range(index: int, preconditions: list[Expr], name: str, location, max_values: int) -> tuple[int, ...]:
    """The range of integer action fluent ``index`` from bounds among the preconditions."""
    lo, hi = -math.inf, math.inf
    ref = Ref(Layer.ACTION, index)
    for p in preconditions:
        for c in conjuncts(p):
            if not isinstance(c, Cmp):
                continue
            if c.left == ref and as_const_number(c.right) is not None:
                op, k = c.op, as_const_number(c.right)
            elif c.right == ref and as_const_number(c.left) is not None:
                op, k = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}[c.op], as_const_number(c.left)
            else:
                continue
            if op in (">=", ">", "=="):
                lo = max(lo, math.ceil(k) if op != ">" else math.floor(k) + 1)
            if op in ("<=", "<", "=="):
                hi = min(hi, math.floor(k) if op != "<" else math.ceil(k) - 1)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise GroundingError(
            f"the integer action fluent {name} needs constant bounds in the action-preconditions"
            f" (e.g. {name} >= 0 ^ {name} <= 3) to have finitely many values", location)
    if hi < lo:
        raise GroundingError(f"the bounds of the integer action fluent {name} leave no value", location)
    if hi - lo + 1 > max_values:
        raise GroundingError(f"the integer action fluent {name} has {hi - lo + 1} values, more than"
                             f" {max_values}", location)
    return tuple(range(int(lo), int(hi) + 1))


# --- the domains phase ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Domains:
    """The values of every ground variable, in the universe's order, and what they were found from.

    ``initial`` is the initial value of each state fluent; ``preconditions``
    are the action preconditions and state-action constraints, lowered, with
    where each is written.
    """

    initial: tuple[Value, ...]
    state: tuple[tuple[Value, ...], ...]
    interm: tuple[tuple[Value, ...], ...]
    action: tuple[tuple[Value, ...], ...]
    preconditions: tuple[tuple[Expr, Location | None], ...]


def find_domains(program: A.RDDLProgram, grounded: Grounded, cpfs: Cpfs, max_int_values: int) -> Domains:
    """The finite domains of ``program``'s ground variables (``max_int_values`` bounds an integer one)."""
    u = grounded.universe
    initial = initial_values(program.instance, u)
    state = [_fixed_domain(u, g) for g in u.state]
    interm = [_fixed_domain(u, g) for g in u.interm]
    action = [_fixed_domain(u, g) for g in u.action]
    preconditions = lower_preconditions(program.domain, grounded)
    for i, g in enumerate(u.action):
        if action[i] is None:
            action[i] = action_int_range(i, [e for e, _ in preconditions], str(g), g.decl.location, max_int_values)
    rules, persist, initial_of, names = {}, {}, {}, {}
    for layer, grounds, domains, table in (
        (Layer.INTERM, u.interm, interm, cpfs.interm_rules),
        (Layer.CUR, u.state, state, cpfs.state_rules),
    ):
        for i, g in enumerate(grounds):
            if domains[i] is not None:
                continue
            key = (layer, i)
            got = table[i]
            rules[key] = got.rules if got else ()
            persist[key] = got is None
            names[key] = (str(g), g.decl.location, got.location if got and got.location else g.decl.location)
            if layer is Layer.CUR:
                initial_of[key] = initial[i]
    if rules:
        def fixed(key):
            layer, i = key
            if layer is Layer.ACTION:
                return action[i]
            return (interm if layer is Layer.INTERM else state)[i]

        solved = IntDomains(rules, persist, initial_of, fixed, names, max_int_values).solve()
        for (layer, i), dom in solved.items():
            (interm if layer is Layer.INTERM else state)[i] = dom
    return Domains(tuple(initial), tuple(state), tuple(interm), tuple(action), tuple(preconditions))


def _fixed_domain(u: Universe, g: GroundFluent) -> tuple[Value, ...] | None:
    """The values of a boolean or object fluent; ``None`` for a number."""
    r = g.decl.range
    if r == "bool":
        return (False, True)
    if r in PRIMITIVE:
        return None
    values = u.types[r]
    if not values:
        raise GroundingError(f"{g.name} has values of the empty type {r}", g.decl.location)
    return values


def initial_values(instance: A.InstanceAST, u: Universe) -> list[Value]:
    """The initial value of every ground state fluent: its default unless ``init-state`` gives one."""
    values = {(g.name, g.args): u.default_value(g.decl) for g in u.state}
    for init in instance.init_state:
        decl = u.decls.get(init.fluent)
        if decl is None or decl.kind != "state-fluent":
            what = "undeclared" if decl is None else f"a {decl.kind}"
            raise GroundingError(f"init-state gives a value to {init.fluent}, which is {what}", init.location)
        args = u.check_args(decl, init.args, init.location)
        values[(decl.name, args)] = u.coerce(init.value, decl, init.location)
    return [values[(g.name, g.args)] for g in u.state]


def lower_preconditions(domain: A.DomainAST, grounded: Grounded) -> list[tuple[Expr, Location | None]]:
    """The action preconditions and state-action constraints as expressions, with their locations."""
    low = grounded.lowerer
    out = []
    for kind, formulas in (("action precondition", domain.preconditions),
                           ("state-action constraint", domain.constraints)):
        for f in formulas:
            with low.grounding(f"an {kind}" if kind[0] == "a" else f"a {kind}", f.location):
                e = low.lower(f.expr, {})
                if any(r.layer in (Layer.NEXT, Layer.INTERM) for r in refs(e)):
                    low.fail("preconditions read the current state and the action only")
            out.append((e, f.location))
    return out
