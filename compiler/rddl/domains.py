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
"""

from __future__ import annotations

import itertools
import math

from ...errors import GroundingError
from ..ir.expr import Cmp, Expr, Layer, Ref, refs
from .bounds import bounds
from .fold import as_const_number, conjuncts, evaluate

_ENUMERATION_LIMIT = 20_000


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
        name, location = self.names[key]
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
        if float(v).is_integer():
            return int(v)
        raise GroundingError(f"the integer fluent {self.names[key][0]} would take the non-integer value {v}",
                             self.names[key][1])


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
