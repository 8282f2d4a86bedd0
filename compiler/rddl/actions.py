"""Joint actions: assignments to the action fluents that the domain allows.

An RDDL agent sets any number of action fluents at once, up to
``max-nondef-actions`` away from their defaults, subject to the
action-preconditions and state-action-constraints. The IR lists the joint
actions explicitly, so they are enumerated here, as combinations of
non-default (fluent, value) choices in fluent order:

* a subtree is pruned as soon as a constraint that mentions the newest
  choice cannot hold whatever the undecided fluents and the state are
  (sound bounds, :mod:`.bounds`); linear constraints such as
  ``sum_{?c} take(?c) <= K`` are checked in constant time;
* each joint action keeps, as its precondition, what the constraints still
  ask of the state once its action values are substituted; combinations whose
  residual is false on its face are dropped;
* a guard (``RddlOptions.max_joint_actions``) stops with a
  :class:`~symbio.errors.LimitError` that says how large the space is.

Labels read like RDDL: ``reboot(c1)``, ``move(r1, @up)``, several joined as
``reboot(c1) ^ reboot(c3)``, ``~f(x)`` for a boolean set away from a true
default, ``f(x) = v`` for a non-boolean value, and ``noop`` for all defaults.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ...errors import GroundingError, LimitError, Location
from ..ir.expr import TRUE, Arith, Cmp, Const, Expr, Layer, Neg, Ref, refs
from ..ir.model import Action
from ..ir.bounds import bounds, truth
from .fold import ZERO, as_const_number, conjuncts, contradictory, mk_and, mk_arith, mk_cmp, mk_neg, number
from ..mdp.simplify import substitute
from ..ir.values import format_value, is_numeric


@dataclass(frozen=True, slots=True)
class ActionVar:
    """A ground action fluent: its name, arguments, values and default value's index."""

    name: str
    args: tuple
    domain: tuple
    default: int

    def show(self, value_index: int) -> str:
        head = self.name if not self.args else f"{self.name}({', '.join(format_value(a, 'rddl') for a in self.args)})"
        value = self.domain[value_index]
        if isinstance(value, bool) and isinstance(self.domain[self.default], bool):
            return head if value else "~" + head
        return f"{head} = {format_value(value, 'rddl')}"


def joint_action_label(avars: list[ActionVar], choices) -> str:
    if not choices:
        return "noop"
    return " ^ ".join(avars[i].show(k) for i, k in choices)


def _numeric(value) -> float | None:
    if isinstance(value, bool):
        return float(value)
    if is_numeric(value):
        return float(value)
    return None


class _Linear:
    """``sum_i coef_i * a_i + rest  op  0`` over the numeric action variables ``a_i``."""

    def __init__(self, coefs: dict[int, float], rest: Expr, op: str, avars: list[ActionVar], rest_bounds):
        self.op = op
        self.rest = rest
        self.vars = sorted(coefs)
        self.coef = {i: coefs[i] for i in self.vars}
        contrib = {i: [coefs[i] * _numeric(v) for v in avars[i].domain] for i in self.vars}
        self.default_part = {i: contrib[i][avars[i].default] for i in self.vars}
        self.contrib = contrib
        lo = [0.0]
        for i in self.vars:
            lo.append(lo[-1] + self.default_part[i])
        self.default_prefix = lo
        self.default_total = lo[-1]
        mins, maxs = [0.0], [0.0]
        for i in reversed(self.vars):
            mins.append(mins[-1] + min(contrib[i]))
            maxs.append(maxs[-1] + max(contrib[i]))
        self.suffix_min = list(reversed(mins))
        self.suffix_max = list(reversed(maxs))
        self.rest_lo, self.rest_hi = rest_bounds

    def delta(self, i: int, value: int) -> float:
        """How far choosing ``value`` for fluent ``i`` moves the sum from its defaults."""
        return self.contrib[i][value] - self.default_part[i]

    def possible(self, frontier: int, moved: float) -> bool:
        """Can it hold once the fluents up to ``frontier`` are decided (``moved``: the choices' deltas, summed)?"""
        k = bisect.bisect_right(self.vars, frontier)
        part = self.default_prefix[k] + moved
        lo = part + self.suffix_min[k] + self.rest_lo
        hi = part + self.suffix_max[k] + self.rest_hi
        op = self.op
        if op == "<=":
            return lo <= 1e-9
        if op == "<":
            return lo < -1e-9
        if op == ">=":
            return hi >= -1e-9
        if op == ">":
            return hi > 1e-9
        if op == "==":
            return lo <= 1e-9 and hi >= -1e-9
        return not (abs(lo) <= 1e-9 and abs(hi) <= 1e-9)

    def total(self, assignment) -> float:
        """The action part of the sum under ``assignment``."""
        total = self.default_total
        for i, k in assignment.chosen.items():
            if i in self.coef:
                total += self.contrib[i][k] - self.default_part[i]
        return total


def _linear_form(e: Expr, numeric_action):
    """(coefficients, rest) with ``e = sum coef_i * action_i + rest``, or None when not linear."""
    if isinstance(e, Ref) and e.layer is Layer.ACTION:
        return ({e.index: 1.0}, ZERO) if numeric_action(e.index) else None
    if not any(r.layer is Layer.ACTION for r in refs(e)):
        return ({}, e)
    if isinstance(e, Neg):
        inner = _linear_form(e.arg, numeric_action)
        return None if inner is None else ({i: -c for i, c in inner[0].items()}, mk_neg(inner[1]))
    if isinstance(e, Arith):
        if e.op in ("+", "-"):
            coefs: dict[int, float] = {}
            rest = ZERO
            for n, a in enumerate(e.args):
                part = _linear_form(a, numeric_action)
                if part is None:
                    return None
                sign = -1.0 if (e.op == "-" and n > 0) else 1.0
                for i, c in part[0].items():
                    coefs[i] = coefs.get(i, 0.0) + sign * c
                rest = mk_arith("+" if sign > 0 else "-", rest, part[1])
            return coefs, rest
        if e.op == "*":
            scale, inner = 1.0, None
            for a in e.args:
                c = as_const_number(a)
                if c is not None:
                    scale *= c
                elif inner is None:
                    inner = a
                else:
                    return None
            part = _linear_form(inner, numeric_action)
            if part is None:
                return None
            return {i: scale * c for i, c in part[0].items()}, mk_arith("*", number(scale), part[1])
    return None


class _Constraint:
    def __init__(self, expr: Expr, location, mentions: frozenset, linear: _Linear | None):
        self.expr = expr
        self.location = location
        self.mentions = mentions
        self.order = tuple(sorted(mentions))
        self.linear = linear
        self.default_residual: Expr = TRUE


class JointActions:
    """Enumerates the joint actions of a grounded domain (see the module docstring)."""

    def __init__(self, avars: list[ActionVar], constraints: list[tuple[Expr, Location | None]],
                 max_nondef: int | None, limit: int, state_bounds, where: str, location: Location | None = None):
        self.avars = avars
        self.location = location  # the instance's, for what no single constraint is to blame
        self.nondef_bound = "" if max_nondef is None else f" (with max-nondef-actions {max_nondef})"
        self.max_nondef = len(avars) if max_nondef is None else max_nondef
        self.limit = limit
        self.state_bounds = state_bounds
        self.where = where
        self.constraints: list[_Constraint] = []
        self._checked: dict[tuple, bool] = {}
        self._residuals: dict[tuple, Expr] = {}
        self.by_var: list[list[_Constraint]] = [[] for _ in avars]
        self.state_only: list[Expr] = []
        for expr, loc in constraints:
            for c in conjuncts(expr):
                self._add(c, loc)
        self.defaults = tuple(v.default for v in avars)
        for c in self.constraints:
            c.default_residual = self._residual(c, _Assignment(self.defaults, {}))
        self.open_defaults = [c for c in self.constraints if c.default_residual != TRUE]
        self.default_false = {id(c) for c in self.open_defaults if c.default_residual == Const(False)}

    def _add(self, e: Expr, loc):
        if e == Const(False):
            raise GroundingError(f"an action precondition of {self.where} is false whatever the agent does", loc)
        mentions = frozenset(r.index for r in refs(e) if r.layer is Layer.ACTION)
        if not mentions:
            settled = self._settle(e)
            if settled == Const(False):
                raise GroundingError(f"an action precondition of {self.where} holds in no state", loc)
            if settled != TRUE:
                self.state_only.append(settled)
            return
        linear = None
        if isinstance(e, Cmp) and e.op in ("<", "<=", ">", ">=", "==", "!="):
            numeric = lambda i: all(_numeric(v) is not None for v in self.avars[i].domain)  # noqa: E731
            left, right = _linear_form(e.left, numeric), _linear_form(e.right, numeric)
            if left is not None and right is not None:
                coefs = dict(left[0])
                for i, c in right[0].items():
                    coefs[i] = coefs.get(i, 0.0) - c
                coefs = {i: c for i, c in coefs.items() if c != 0}
                rest = mk_arith("-", left[1], right[1])
                rb = bounds(rest, self.state_bounds)
                if isinstance(rb, tuple):
                    linear = _Linear(coefs, rest, e.op, self.avars, rb)
        c = _Constraint(e, loc, mentions, linear)
        self.constraints.append(c)
        for i in mentions:
            self.by_var[i].append(c)

    # --- checks ----------------------------------------------------------------------

    def _settle(self, e: Expr) -> Expr:
        """``e`` as true or false when the state cannot change its value."""
        if isinstance(e, Const):
            return e
        lo, hi = truth(bounds(e, self.state_bounds))
        if lo == 1:
            return TRUE
        if hi == 0:
            return Const(False)
        return e

    def _residual(self, c: _Constraint, assignment: "_Assignment", total: float | None = None) -> Expr:
        # it depends only on the non-default choices among the fluents c mentions (on their
        # sum, when linear: ``total``, carried down the enumeration): joint actions share it
        if c.linear is not None:
            if total is None:
                total = c.linear.total(assignment)
            key = (id(c), total)
        else:
            key = (id(c), tuple(ik for ik in assignment.chosen.items() if ik[0] in c.mentions))
        hit = self._residuals.get(key)
        if hit is None:
            if c.linear is not None:
                hit = self._settle(mk_cmp(c.linear.op, mk_arith("+", number(total), c.linear.rest), ZERO))
            else:
                binding = {Ref(Layer.ACTION, i): self.avars[i].domain[assignment[i]] for i in c.mentions}
                hit = self._settle(substitute(c.expr, binding))
            self._residuals[key] = hit
        return hit

    def _possible(self, c: _Constraint, frontier: int, chosen: dict[int, int], sums: dict, value: int) -> bool:
        """Can ``c`` hold once fluent ``frontier`` takes ``value`` (``sums``: the parent's, without it)?"""
        lin = c.linear
        if lin is not None:
            moved = sums.get(id(c))
            return lin.possible(frontier, (0.0 if moved is None else moved[0]) + lin.delta(frontier, value))
        # the answer depends only on the decided values of the fluents c mentions
        key = (id(c), tuple(chosen.get(j, self.defaults[j]) if j <= frontier else -1 for j in c.order))
        hit = self._checked.get(key)
        if hit is None:
            hit = self._checked[key] = self._bounded_possible(c, frontier, chosen)
        return hit

    def _bounded_possible(self, c: _Constraint, frontier: int, chosen: dict[int, int]) -> bool:
        avars = self.avars

        def rb(ref):
            if ref.layer is Layer.ACTION:
                i = ref.index
                if i > frontier:
                    dom = avars[i].domain
                    nums = [_numeric(v) for v in dom]
                    if all(n is not None for n in nums):
                        return (min(nums), max(nums))
                    return frozenset(dom)
                v = avars[i].domain[chosen.get(i, avars[i].default)]
                return (int(v), int(v)) if isinstance(v, bool) else (v, v) if is_numeric(v) else frozenset((v,))
            return self.state_bounds(ref)

        return truth(bounds(c.expr, rb))[1] == 1

    # --- enumeration -------------------------------------------------------------------

    def _space(self) -> str:
        n = len(self.avars)
        choices = [len(v.domain) - 1 for v in self.avars]
        k = min(self.max_nondef, n)
        if k >= n:  # every subset: the product, not the O(n k) sums below (3,000 fluents took seconds)
            total = math.prod(float(1 + c) for c in choices)
        else:
            # the number of assignments with at most k non-default fluents (elementary symmetric sums)
            e = [1.0] + [0.0] * k
            for c in choices:
                for j in range(k, 0, -1):
                    e[j] += e[j - 1] * c
            total = sum(e)
        if math.isinf(total):
            shown = f"about 10^{int(sum(math.log10(1 + c) for c in choices))}"
        else:
            shown = f"{total:.3g}" if total >= 1e6 else str(int(total))
        bound = "unbounded" if self.max_nondef >= n else str(self.max_nondef)
        return f"{n} ground action fluents, max-nondef-actions {bound}: {shown} combinations before the preconditions"

    def enumerate(self) -> list[Action]:
        avars = self.avars
        n = len(avars)
        found: list[tuple[tuple, list]] = []   # (choices, residual conjuncts): labelled once all are found
        visits = 0
        visit_limit = 64 * self.limit + 100_000
        # depth-first stack of (frontier, chosen, sums): chosen holds (var, value index) pairs in
        # var order; sums maps each linear constraint the choices touch to (the choices' deltas,
        # its action part), so the checks below cost O(1) however many choices a node has
        stack: list[tuple[int, tuple, dict]] = [(-1, (), {})]
        while stack:
            frontier, chosen, sums = stack.pop()
            visits += 1
            if visits > visit_limit:
                raise LimitError(f"the joint actions of {self.where} take too long to enumerate ({self._space()});"
                                 " raise --max-joint-actions (RddlOptions.max_joint_actions) or lower max-nondef-actions")
            residuals = self._admit(dict(chosen), sums)
            if residuals is not None:
                found.append((chosen, residuals))
                if len(found) > self.limit:
                    raise LimitError(
                        f"{self.where} has more than {self.limit} joint actions ({self._space()} prune them);"
                        " raise --max-joint-actions (RddlOptions.max_joint_actions), or lower max-nondef-actions in the instance")
            if len(chosen) >= self.max_nondef:
                continue
            as_dict = dict(chosen)
            children = []
            for i in range(frontier + 1, n):
                var = avars[i]
                touching = self.by_var[i]
                for k in range(len(var.domain)):
                    if k == var.default:
                        continue
                    as_dict[i] = k
                    if all(self._possible(c, i, as_dict, sums, k) for c in touching):
                        children.append((i, chosen + ((i, k),), self._moved(sums, touching, i, k)))
                    del as_dict[i]
            stack.extend(reversed(children))  # depth first, in fluent order
        if not found:
            raise GroundingError(f"no joint action of {self.where} satisfies the action preconditions"
                                 f"{self.nondef_bound}", self.location)
        actions = []
        for chosen, residuals in found:
            values = list(self.defaults)
            for i, k in chosen:
                values[i] = k
            actions.append(Action(joint_action_label(avars, chosen), tuple(values), mk_and(*residuals), None))
        return actions

    @staticmethod
    def _moved(sums: dict, touching: list, i: int, k: int) -> dict:
        """``sums`` after fluent ``i`` takes value ``k`` (a new dict when a linear constraint mentions ``i``)."""
        child = None
        for c in touching:
            lin = c.linear
            if lin is None:
                continue
            if child is None:
                child = dict(sums)
            d = lin.delta(i, k)
            moved, total = child.get(id(c), (0.0, lin.default_total))
            child[id(c)] = (moved + d, total + d)
        return sums if child is None else child

    def _admit(self, assignment: dict[int, int], sums: dict) -> list | None:
        """What the constraints still ask of the state under this joint action; None when it is not allowed."""
        residuals = list(self.state_only)
        touched = {id(c): c for i in assignment for c in self.by_var[i]}
        if any(cid not in touched for cid in self.default_false):
            return None
        for c in self.open_defaults:  # what the untouched constraints ask of the state
            if id(c) not in touched:
                residuals.extend(conjuncts(c.default_residual))
        full = _Assignment(self.defaults, assignment)
        for cid, c in touched.items():
            r = self._residual(c, full, sums[cid][1] if c.linear is not None else None)
            if r == Const(False):
                return None
            if r != TRUE:
                residuals.extend(conjuncts(r))
        if contradictory(residuals):
            return None
        return residuals


class _Assignment:
    """Value indices of every action fluent: the defaults, except a few non-default choices."""

    __slots__ = ("defaults", "chosen")

    def __init__(self, defaults: tuple, chosen: dict):
        self.defaults = defaults
        self.chosen = chosen

    def __getitem__(self, i: int) -> int:
        k = self.chosen.get(i)
        return self.defaults[i] if k is None else k
