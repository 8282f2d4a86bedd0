"""A model specialised to one ground action: the decision lists it can reach.

With the action fixed, every rule about another action folds to ``false`` and
drops out, and the parents of a CPD shrink to state variables, so most
CPDs tabulate (:class:`~symbio.compiler.mdp.evaluate.CPDEvaluator`). The flat
builder expands successors with one program per action; the factored sampler
groups its rows by action and does the same.
"""

from __future__ import annotations

from .evaluate import Compiler, CPDEvaluator, RewardEvaluator, Tables
from ..ir.expr import FALSE, TRUE, Layer, refs
from ..ir.model import CPD, Categorical, Model, Outcome, Reward, RewardTerm, Rule
from .simplify import Specializer


def specialize_cpd(cpd: CPD, action_values, action_domains, spec: Specializer | None = None) -> CPD:
    """The decision list of ``cpd`` under one action (``None``: no action)."""
    spec = spec or Specializer(action_values, action_domains)
    rules = []
    for r in cpd.rules:
        c = spec.fold(r.condition)
        if c == FALSE:
            continue
        dist = Categorical(tuple(Outcome(spec.fold(o.prob), spec.fold(o.value)) for o in r.dist.outcomes))
        rules.append(Rule(c, dist, r.source))
        if c == TRUE:
            break
    return CPD(tuple(rules), cpd.default)


def specialize_reward(reward: Reward, action_values, action_domains, spec: Specializer | None = None) -> Reward:
    spec = spec or Specializer(action_values, action_domains)
    terms = []
    for t in reward.terms:
        c = spec.fold(t.condition)
        if c == FALSE:
            continue
        terms.append(RewardTerm(c, spec.fold(t.value), t.source))
    return Reward(reward.mode, tuple(terms))


class ActionProgram:
    """Everything needed to expand (or sample) the successors of one ground action."""

    def __init__(self, model: Model, compiler: Compiler, tables: Tables, a: int, describe):
        action = model.actions[a]
        doms = [v.domain for v in model.action_vars]
        av = action.assignment
        self.label = model.action_label(a)
        spec = Specializer(av, doms)
        self.precondition = compiler.bool_fn(spec.fold(action.precondition))
        self.interm = [
            CPDEvaluator(compiler, specialize_cpd(c, av, doms, spec), tables.interm[k], Layer.INTERM, k, describe)
            for k, c in enumerate(model.interm_cpds)
        ]
        self.next = [
            CPDEvaluator(compiler, specialize_cpd(c, av, doms, spec), tables.state[j], Layer.NEXT, j, describe)
            for j, c in enumerate(model.next_cpds)
        ]
        reward = specialize_reward(model.reward, av, doms, spec)
        self.reward = RewardEvaluator(compiler, reward)
        self.reward_needs_branches = any(
            ref.layer in (Layer.INTERM, Layer.NEXT) for t in reward.terms for e in (t.condition, t.value) for ref in refs(e)
        )
