"""Lifting RDDL's randomness into the IR's finite distributions.

In the IR only CPDs are random: expressions are deterministic. An RDDL cpf,
though, may put a distribution anywhere: ``KronDelta(x) | Bernoulli(p)``,
``if (Bernoulli(p)) then ... else ...``, a sum of Bernoullis. A random
expression lowers here to a *mixture*: a list of ``(probability, value)``
branches whose probabilities and values are deterministic IR expressions
(they may read the state). Every occurrence of a distribution is an
independent draw, as RDDL means it, so two random operands combine by their
cross product; :class:`~symbio.errors.LimitError` guards the blow-up.

A cpf's outer if/elif/else and switch with deterministic conditions become
the rules of a decision list (:meth:`Lifter.rules`); what is left at each
leaf is one mixture, the rule's :class:`~symbio.compiler.ir.Categorical`.
Rewards are split into their top-level terms and, when random, replaced by
their expectation (the IR's reward is an expectation anyway).
"""

from __future__ import annotations

from ...errors import LimitError
from . import ast as A
from ..ir.expr import TRUE, Const, Expr, Ite
from .fold import (
    BOOL,
    ONE,
    ZERO,
    Arith,
    as_const_number,
    mk_and,
    mk_arith,
    mk_call,
    mk_ite,
    mk_neg,
    mk_not,
    mk_sum,
    number,
)
from .ground import Lowerer, has_random
from ..ir.model import RewardTerm

Mixture = list  # of (probability Expr, value Expr)

_CONTINUOUS = {
    "Normal", "Uniform", "Exponential", "Weibull", "Gamma", "Beta", "Pareto", "Student", "Gumbel",
    "Laplace", "Cauchy", "Gompertz", "ChiSquare", "Kumaraswamy", "Dirichlet",
}


class Lifter:
    """Mixtures, decision lists and reward terms on top of a :class:`Lowerer`."""

    def __init__(self, lowerer: Lowerer, max_outcomes: int):
        self.low = lowerer
        self.max_outcomes = max_outcomes

    def fail(self, message: str):
        self.low.fail(message)

    # --- mixtures -------------------------------------------------------------------------

    def _merge(self, branches) -> Mixture:
        """Drop impossible branches and add up the probabilities of equal values."""
        probs: dict[Expr, Expr] = {}
        for p, v in branches:
            if p == ZERO:
                continue
            probs[v] = mk_arith("+", probs[v], p) if v in probs else p
        out = [(p, v) for v, p in probs.items() if p != ZERO]
        self._guard(len(out))
        return out

    def _guard(self, count: int):
        if count > self.max_outcomes:
            raise LimitError(
                f"lifting the random sub-expressions gives more than {self.max_outcomes} outcomes"
                f" (in {self.low.context}); every occurrence of a distribution is an independent draw,"
                " so their combinations multiply (raise --max-lifted-outcomes)",
                self.low.location,
            )

    def _cross(self, left: Mixture, right: Mixture, combine) -> Mixture:
        if len(left) * len(right) > 4 * self.max_outcomes:
            self._guard(len(left) * len(right))
        return self._merge(
            (mk_arith("*", pl, pr), combine(vl, vr)) for pl, vl in left for pr, vr in right
        )

    def mixture(self, node: A.Node, env: dict) -> Mixture:
        if not has_random(node):
            return [(ONE, self.low.lower(node, env))]
        low = self.low
        if isinstance(node, A.Dist):
            return self._distribution(node, env)
        if isinstance(node, A.Discrete):
            return self._discrete(node, env)
        if isinstance(node, A.Unary):
            inner = self.mixture(node.arg, env)
            op = {"~": mk_not, "-": mk_neg}.get(node.op, lambda x: x)
            return self._merge((p, op(v)) for p, v in inner)
        if isinstance(node, A.Binary):
            left, right = self.mixture(node.left, env), self.mixture(node.right, env)
            return self._cross(left, right, lambda a, b: low.combine(node.op, a, b))
        if isinstance(node, A.Aggregate):
            return self._aggregate(node, env)
        if isinstance(node, A.Call):
            acc: Mixture = [(ONE, ())]
            for a in node.args:
                acc = self._cross(acc, self.mixture(a, env), lambda t, v: t + (v,))
            return self._merge((p, low.call(node.name, list(args))) for p, args in acc)
        if isinstance(node, A.If):
            return self._if(node, env)
        if isinstance(node, A.Switch):
            if has_random(node.subject):
                self.fail("a switch on a random value")
            tests = low.switch_tests(node, env)
            result = self.mixture(tests[-1][1], env)
            for cond, branch in reversed(tests[:-1]):
                result = self._choose(cond, self.mixture(branch, env), result)
            return result
        self.fail(f"randomness inside {type(node).__name__.lower()} expressions is not supported")

    def _distribution(self, node: A.Dist, env) -> Mixture:
        name = node.name
        if name in ("KronDelta", "DiracDelta"):
            if len(node.args) != 1:
                self.fail(f"{name} takes one argument")
            return self.mixture(node.args[0], env)
        if name == "Bernoulli":
            if len(node.args) != 1:
                self.fail("Bernoulli takes one argument")
            out = []
            for p, q in self.mixture(node.args[0], env):
                out.append((mk_arith("*", p, q), Const(True)))
                out.append((mk_arith("*", p, mk_arith("-", ONE, q)), Const(False)))
            return self._merge(out)
        if name in _CONTINUOUS:
            self.fail(f"{name} is a continuous distribution: it cannot be grounded to a finite model")
        self.fail(f"the distribution {name} has no finite support symbio can enumerate")

    def _discrete(self, node: A.Discrete, env) -> Mixture:
        low = self.low
        values, probs, otherwise = [], [], None
        for value_node, prob_node in node.cases:
            v = low.lower(value_node, env)
            if not isinstance(v, Const):
                self.fail("the values of Discrete must be literals")
            if low.u.type_of_value.get(v.value) != node.type_name and v.value not in low.u.values_of(node.type_name):
                self.fail(f"{v.value} is not a value of {node.type_name}")
            if isinstance(prob_node, A.Unsupported) and prob_node.what == "otherwise":
                otherwise = len(values)
                probs.append(None)
            else:
                if has_random(prob_node):
                    self.fail("a random probability in Discrete")
                probs.append(low.lower(prob_node, env))
            values.append(v)
        if otherwise is not None:
            probs[otherwise] = mk_arith("-", ONE, mk_sum([p for p in probs if p is not None]))
        if node.normalise:
            total = mk_sum(probs)
            probs = [mk_arith("/", p, total) for p in probs]
        consts = [as_const_number(p) for p in probs]
        if all(c is not None for c in consts):
            total = sum(consts)
            if abs(total - 1.0) > 1e-6:
                self.fail(f"the probabilities of Discrete sum to {total!r}, not 1")
            if total != 1.0:  # rounding in the author's decimals: renormalise exactly
                probs = [number(c / total) for c in consts]
        return self._merge(zip(probs, values))

    def _aggregate(self, node: A.Aggregate, env) -> Mixture:
        low = self.low
        op = node.op
        if op in ("argmax", "argmin"):
            self.fail(f"a random expression inside {op}")
        parts = [self.mixture(node.body, sub) for sub in low.bindings(node.params, env)]
        if op in ("forall", "exists", "sum", "prod"):
            binary = {"forall": "^", "exists": "|", "sum": "+", "prod": "*"}[op]
            start = {"forall": Const(True), "exists": Const(False), "sum": ZERO, "prod": ONE}[op]
            acc: Mixture = [(ONE, start)]
            for m in parts:
                acc = self._cross(acc, m, lambda a, b: low.combine(binary, a, b))
            return acc
        if not parts:
            self.fail(f"{op} over an empty type")
        acc = parts[0]
        for m in parts[1:]:
            if op == "avg":
                acc = self._cross(acc, m, lambda a, b: mk_arith("+", a, b))
            else:
                acc = self._cross(acc, m, lambda a, b: mk_call(op, [a, b]))
        if op == "avg":
            acc = self._merge((p, mk_arith("/", v, number(len(parts)))) for p, v in acc)
        return acc

    def _choose(self, cond: Expr, then: Mixture, else_: Mixture) -> Mixture:
        """``if cond then A else B`` with a deterministic, state-dependent ``cond``."""
        if isinstance(cond, Const):
            return then if cond.value else else_
        pt = {v: p for p, v in then}
        pe = {v: p for p, v in else_}
        out = []
        for v in list(pt) + [v for v in pe if v not in pt]:
            out.append((mk_ite(cond, pt.get(v, ZERO), pe.get(v, ZERO), self.low.kind), v))
        return self._merge(out)

    def _if(self, node: A.If, env) -> Mixture:
        low = self.low
        if not has_random(node.cond):
            cond = low.lower(node.cond, env)
            if isinstance(cond, Const):
                return self.mixture(node.then if cond.value else node.else_, env)
            return self._choose(cond, self.mixture(node.then, env), self.mixture(node.else_, env))
        # The condition's draw is independent of the branches' draws, so with
        # q = P(cond holds | state) = sum_i p_i * [value_i], P(v) = q P_then(v) + (1 - q) P_else(v):
        # linear in the length of an if-chain of random conditions, where
        # expanding outcome by outcome would copy the else-branch at every level.
        then, else_ = self.mixture(node.then, env), self.mixture(node.else_, env)
        q = mk_sum([mk_arith("*", p, number(bool(v.value)) if isinstance(v, Const) else v)
                    for p, v in self.mixture(node.cond, env)])
        not_q = mk_arith("-", ONE, q)
        pt = {v: p for p, v in then}
        pe = {v: p for p, v in else_}
        out = []
        for v in list(pt) + [v for v in pe if v not in pt]:
            out.append((mk_arith("+", mk_arith("*", q, pt.get(v, ZERO)), mk_arith("*", not_q, pe.get(v, ZERO))), v))
        return self._merge(out)

    # --- decision lists ---------------------------------------------------------------------

    def rules(self, node: A.Node, env: dict) -> list[tuple[Expr, Mixture]]:
        """The decision list of a cpf body: (condition, mixture), the last condition true."""
        low = self.low
        if isinstance(node, A.If) and not has_random(node.cond):
            cond = low.lower(node.cond, env)
            if isinstance(cond, Const):
                return self.rules(node.then if cond.value else node.else_, env)
            then = [(mk_and(cond, c), m) for c, m in self.rules(node.then, env)]
            return then + self.rules(node.else_, env)
        if isinstance(node, A.Switch) and not has_random(node.subject):
            out = []
            for cond, branch in low.switch_tests(node, env):
                out.extend((mk_and(cond, c), m) for c, m in self.rules(branch, env))
            return out
        if isinstance(node, A.Dist) and node.name == "KronDelta" and len(node.args) == 1:
            inner = node.args[0]
            if isinstance(inner, (A.If, A.Switch)):
                return self.rules(inner, env)
        return [(TRUE, self.mixture(node, env))]

    # --- rewards ------------------------------------------------------------------------------

    def expectation(self, node: A.Node, env: dict) -> Expr:
        if not has_random(node):
            return self.low.lower(node, env)
        return mk_sum([mk_arith("*", p, v) for p, v in self.mixture(node, env)])

    def reward_terms(self, node: A.Node, env: dict, negate: bool = False) -> list[RewardTerm]:
        """The additive terms of a reward: top-level sums, differences and ``sum_{...}`` split."""
        if isinstance(node, A.Binary) and node.op in ("+", "-"):
            return self.reward_terms(node.left, env, negate) + self.reward_terms(
                node.right, env, negate != (node.op == "-"))
        if isinstance(node, A.Unary) and node.op in ("-", "+"):
            return self.reward_terms(node.arg, env, negate != (node.op == "-"))
        if isinstance(node, A.Aggregate) and node.op == "sum":
            out = []
            for sub in self.low.bindings(node.params, env):
                out.extend(self.reward_terms(node.body, sub, negate))
            return out
        value = self.expectation(node, env)
        if negate:
            value = mk_neg(value)
        term = self._term(value)
        return [] if term is None else [term]

    def _term(self, v: Expr) -> RewardTerm | None:
        low = self.low
        if v == ZERO:
            return None
        if isinstance(v, Const):
            return RewardTerm(TRUE, number(v.value), low.location)
        if low.kind(v) == BOOL:
            return RewardTerm(v, ONE, low.location)
        if isinstance(v, Arith) and v.op == "*" and as_const_number(v.args[0]) is not None:
            rest = v.args[1:]
            if all(low.kind(x) == BOOL for x in rest):
                return RewardTerm(mk_and(*rest), v.args[0], low.location)
        if isinstance(v, Ite):
            if v.else_ == ZERO:
                return RewardTerm(v.cond, v.then_, low.location)
            if v.then_ == ZERO:
                return RewardTerm(mk_not(v.cond), v.else_, low.location)
        return RewardTerm(TRUE, v, low.location)
