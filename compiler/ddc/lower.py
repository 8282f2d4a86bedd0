"""Lowering ground DDC instances to the IR.

Every ground instance becomes an IR entry: a :class:`~symbio.compiler.ir.Rule`
of its variable's decision list (in first-match order: clause order, then
the Prolog order of the body's solutions), a precondition disjunct of its
action, a reward term, a terminal disjunct; :mod:`.conditions` turns an
instance's body into the entry's condition. The root state is what the
variables' ``t+1`` rules give at the real step (:mod:`.root`).

The steps, each handing its value to the next: the variables and their
defaults, the actions, the decision lists under a provisional layout, the
evaluation order (and the decision lists again under the ordered layout when
it differs), the model, its root state.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Mapping, Sequence

from ...errors import GroundingError, Location
from .conditions import Conditions, Layout, ObservationRead, categorical
from .frame import FrameDeclarations, default_for
from .ground import Grounding, Instance, PythonGrounder, Reach, head_value
from .options import DdcOptions
from .root import check_observations, root_states
from .rules import ADM, MAXV, NEXT, PRIOR, REWARD, STEP, STOP, NormalisedProgram, TimedRule
from ..ir.expr import FALSE, TRUE, And, Cmp, Const, Defined, Expr, Layer, Not, Or, Ref, conj, disj, refs
from ..ir.model import (
    CPD,
    UNDEF,
    Action,
    Default,
    DefaultKind,
    InitialState,
    Model,
    Reward,
    RewardMode,
    RewardTerm,
    Rule,
    Variable,
    VarType,
)
from ..ir.values import Compound, Value, format_value, is_numeric, sort_key

# (rule id, rule, its instances in first-match order), in clause order
RuleInstances = tuple[int, TimedRule, Sequence[Instance]]


@dataclass(frozen=True)
class Variables:
    """The ground random variables: state (``t+1``, prior) and per-step intermediates."""

    state: tuple[Value, ...]
    interm: tuple[Value, ...]
    locs: Mapping[Value, Location]   # the first rule of each variable

    def reordered(self, state_order: Sequence[int], interm_order: Sequence[int]) -> "Variables":
        """The same variables, each kind in the given order of its indices."""
        return Variables(tuple(self.state[i] for i in state_order), tuple(self.interm[i] for i in interm_order),
                         self.locs)


@dataclass(frozen=True)
class GroundActions:
    """The actions in first-match order, where each is first admitted, and its ``adm`` instances."""

    values: tuple[Value, ...]
    locs: Mapping[Value, Location]
    admissions: Mapping[Value, tuple[Instance, ...]]


@dataclass(frozen=True)
class DecisionLists:
    """The IR rules of every variable under one layout, and the observations the real step tests."""

    next: Mapping[Value, tuple[Rule, ...]]     # state variable -> its t+1 rules
    root: Mapping[Value, tuple[Rule, ...]]     # state variable -> its rules at the real step
    interm: Mapping[Value, tuple[Rule, ...]]   # intermediate -> its per-step rules
    observations_read: frozenset[ObservationRead]


def lower(spec: NormalisedProgram, grounding: Grounding, observations, options: DdcOptions) -> Model:
    """The IR model of a grounded DDC program, its root state from ``observations``."""
    ordered = ordered_instances(spec.rules, grounding)
    variables = ground_variables(ordered)
    decl = FrameDeclarations(spec.defaults, spec.undefined, generate=options.frame_axioms)
    defaults = variable_defaults(variables, spec.shifted, decl)
    actions = ground_actions(ordered, Location(spec.sources[0]) if spec.sources else None)
    domains = MappingProxyType(
        {v: domain(v, grounding.reach, defaults) for v in variables.state + variables.interm})
    py = PythonGrounder(spec.engine)

    # provisional indices first; the evaluation order is fixed from their reads
    conditions = Conditions(Layout.of(variables.state, variables.interm, actions.values), domains, py,
                            grounding.reach)
    lists = decision_lists(ordered, variables, conditions)
    state_order = evaluation_order(variables.state, lists.next, lists.root, Layer.NEXT, variables.locs)
    interm_order = evaluation_order(variables.interm, lists.interm, {}, Layer.INTERM, variables.locs)
    if state_order != list(range(len(variables.state))) or interm_order != list(range(len(variables.interm))):
        variables = variables.reordered(state_order, interm_order)
        conditions = Conditions(Layout.of(variables.state, variables.interm, actions.values), domains, py,
                                grounding.reach)
        lists = decision_lists(ordered, variables, conditions)

    s_vars = tuple(Variable(v, domains[v], VarType.ENUM, variables.locs[v]) for v in variables.state)
    i_vars = tuple(Variable(v, domains[v], VarType.ENUM, variables.locs[v]) for v in variables.interm)
    for var in s_vars + i_vars:
        if not var.domain:
            raise GroundingError(f"{var} can never take a value (no rule for it is ever applicable)", var.source)
    reward_mode = RewardMode.ADDITIVE if options.reward_mode == "additive" else RewardMode.FIRST_MATCH
    action_entries = tuple(
        Action(a, (i,), precondition(a, actions.admissions[a], conditions), actions.locs[a])
        for i, a in enumerate(actions.values)
    )
    reward = lower_reward(ordered, conditions, reward_mode)
    terminal = lower_terminal(ordered, conditions)
    model = Model(
        name=spec.name,
        language="ddc",
        state_vars=s_vars,
        action_vars=(Variable("action", actions.values, VarType.ENUM),),
        actions=action_entries,
        next_cpds=tuple(CPD(lists.next[v], defaults[v]) for v in variables.state),
        reward=reward,
        initial=(InitialState(1.0, tuple(UNDEF for _ in s_vars)),),  # replaced by the root state below
        discount=spec.discount,
        horizon=spec.horizon,
        interm_vars=i_vars,
        interm_cpds=tuple(CPD(lists.interm[v], defaults[v]) for v in variables.interm),
        terminal=terminal,
        terminal_reward=terminal_reward(reward),
        terminal_source=next((rule.loc for _rid, rule, _insts in _of_kind(ordered, STOP)), None),
        max_value=max_value(ordered, spec.static_max_value),
        sources=tuple(spec.sources),
        info=(
            ("clauses", spec.n_timed),
            ("frame_rules_written", spec.frame_rules),
            ("ground_instances", sum(len(v) for v in grounding.instances.values())),
        ),
    )
    model = replace(model, initial=root_states(model, lists.root, spec.rules))
    check_observations(observations, lists.observations_read)
    return model


def ordered_instances(rules: Sequence[TimedRule], grounding: Grounding) -> tuple[RuleInstances, ...]:
    """Every rule's instances, rules in clause order (then rule id)."""
    items = sorted(grounding.instances.items(), key=lambda kv: (rules[kv[0]].clause, kv[0]))
    return tuple((rid, rules[rid], insts) for rid, insts in items)


def _of_kind(ordered: Sequence[RuleInstances], *kinds: str):
    return ((rid, rule, insts) for rid, rule, insts in ordered if rule.kind in kinds)


# --- variables and actions ---------------------------------------------------------------


def ground_variables(ordered: Sequence[RuleInstances]) -> Variables:
    """The heads of the NEXT/PRIOR (state) and STEP (intermediate) instances, first seen first."""
    state, interm = {}, {}
    for _rid, rule, insts in _of_kind(ordered, NEXT, PRIOR, STEP):
        table = interm if rule.kind == STEP else state
        for inst in insts:
            table.setdefault(head_value(inst), rule.loc)
    both = set(state) & set(interm)
    if both:
        var = next(iter(both))
        raise GroundingError(
            f"{format_value(var)} has both t+1 rules and per-step rules that read the action;"
            " symbio cannot tell whether it is state or an effect of the step",
            state[var],
        )
    return Variables(tuple(state), tuple(interm), MappingProxyType({**state, **interm}))


def variable_defaults(variables: Variables, shifted: frozenset[str],
                      decl: FrameDeclarations) -> Mapping[Value, Default]:
    """What each variable does when none of its rules matches (:mod:`.frame`)."""
    out = {v: default_for(v, _indicator(v) in shifted, decl, variables.locs[v]) for v in variables.state}
    out.update({v: default_for(v, True, decl, variables.locs[v]) for v in variables.interm})
    return MappingProxyType(out)


def domain(var: Value, reach: Reach, defaults: Mapping[Value, Default]) -> tuple:
    """Values in the standard order of terms: the same whichever grounder ran.

    A declared default value (``symbio_default``) is one of them.
    """
    values = list(reach.sorted_values(var)) if var in reach.values else []
    default = defaults.get(var)
    if default is not None and default.kind is DefaultKind.VALUE and default.value not in values:
        values = sorted(values + [default.value], key=sort_key)
    return tuple(values)


def ground_actions(ordered: Sequence[RuleInstances], domain: Location | None = None) -> GroundActions:
    """The heads of the ``adm`` instances; an error if there is none (at the first
    ``adm`` clause, else at ``domain``, the domain's file)."""
    admissions: dict[Value, list[Instance]] = {}
    locs = {}
    first = None
    for _rid, rule, insts in _of_kind(ordered, ADM):
        first = first or rule.loc
        for inst in insts:
            a = head_value(inst)
            if a not in admissions:
                admissions[a] = []
                locs[a] = rule.loc
            admissions[a].append(inst)
    if not admissions:
        if first is None:
            raise GroundingError("the domain has no adm(action(A)):t clause, so no action is ever applicable",
                                 domain)
        raise GroundingError("the domain has no applicable action (no adm(action(A)):t clause ever holds)", first)
    return GroundActions(tuple(admissions), MappingProxyType(locs),
                         MappingProxyType({a: tuple(v) for a, v in admissions.items()}))


def _indicator(var: Value) -> str:
    if isinstance(var, Compound):
        return f"{var.functor}/{len(var.args)}"
    return f"{var}/0"


# --- decision lists --------------------------------------------------------------------------


def decision_lists(ordered: Sequence[RuleInstances], variables: Variables, conditions: Conditions) -> DecisionLists:
    """The t+1, real-step and per-step rules of every variable, in first-match order."""
    next_rules, root_rules, read = _state_rules(ordered, variables.state, conditions)
    return DecisionLists(next_rules, root_rules, _interm_rules(ordered, variables.interm, conditions), read)


def _state_rules(ordered, state_vars, conditions: Conditions):
    keyed_next, keyed_root = [], []
    read: set[ObservationRead] = set()
    wanted = set(state_vars)
    for rid, rule, insts in _of_kind(ordered, NEXT, PRIOR):
        for k, inst in enumerate(insts):
            var = head_value(inst)
            if var not in wanted:
                continue
            dist = None
            if rule.kind == NEXT:
                cond = conditions.step(inst)
                if cond is not None and cond != FALSE:
                    dist = categorical(inst)
                    keyed_next.append(((rule.late, rule.clause, rid, k), var, Rule(cond, dist, rule.loc)))
            # at the real step: the variable's own t+1 rules, its priors, then shifted per-step rules
            group = 2 if rule.late else (1 if rule.kind == PRIOR else 0)
            rcond, observed = conditions.root(inst)
            read.update(observed)
            if rcond is not None and rcond != FALSE:
                dist = dist or categorical(inst)
                keyed_root.append(((group, rule.clause, rid, k), var, Rule(rcond, dist, rule.loc)))
    return _by_variable(state_vars, keyed_next), _by_variable(state_vars, keyed_root), frozenset(read)


def _interm_rules(ordered, interm_vars, conditions: Conditions):
    keyed = []
    for rid, rule, insts in _of_kind(ordered, STEP):
        for k, inst in enumerate(insts):
            var = head_value(inst)
            cond = conditions.step(inst)
            if cond is not None and cond != FALSE:
                keyed.append(((rule.clause, rid, k), var, Rule(cond, categorical(inst), rule.loc)))
    return _by_variable(interm_vars, keyed)


def _by_variable(variables, keyed) -> Mapping[Value, tuple[Rule, ...]]:
    """``(key, variable, rule)`` triples as each variable's rules in key order."""
    out: dict[Value, list[Rule]] = {v: [] for v in variables}
    for _key, var, rule in sorted(keyed, key=lambda x: x[0]):
        out[var].append(rule)
    return MappingProxyType({v: tuple(rules) for v, rules in out.items()})


def evaluation_order(variables, rules_by_var, root_rules_by_var, layer: Layer, locs) -> list[int]:
    """A topological order of ``variables`` by their same-layer reads (stable)."""
    index = {v: i for i, v in enumerate(variables)}
    deps = {i: set() for i in range(len(variables))}
    for table in (rules_by_var, root_rules_by_var):
        for var, rules in table.items():
            i = index[var]
            for rule in rules:
                for e in [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]:
                    for r in refs(e):
                        if r.layer is layer and r.index != i:
                            deps[i].add(r.index)
                        elif r.layer is layer and r.index == i:
                            raise GroundingError(
                                f"{format_value(var)} reads its own value of the same step"
                                f" (a cycle: {format_value(var)} ({rule.source}) -> {format_value(var)});"
                                " through a negation it has no meaning (HYPE's Prolog would loop on it)",
                                rule.source
                            )
    order, done, visiting = [], set(), []

    def visit(i):
        if i in done:
            return
        if i in visiting:
            cycle = visiting[visiting.index(i):] + [i]
            names = " -> ".join(f"{format_value(variables[k])} ({locs.get(variables[k])})" for k in cycle)
            raise GroundingError(f"the values of one step depend on each other in a cycle: {names};"
                                 " through a negation it has no meaning (HYPE's Prolog would loop on it)",
                                 locs.get(variables[i]))
        visiting.append(i)
        for d in sorted(deps[i]):
            visit(d)
        visiting.pop()
        done.add(i)
        order.append(i)

    for i in range(len(variables)):
        visit(i)
    return order


# --- preconditions, reward, terminal ------------------------------------------------------------


def precondition(action: Value, admissions: Sequence[Instance], conditions: Conditions) -> Expr:
    """The disjunction of the action's ``adm`` conditions; they may read only the current state."""
    parts = []
    for inst in admissions:
        cond = conditions.step(inst)
        if cond is None:
            continue
        for r in refs(cond):
            if r.layer is not Layer.CUR:
                raise GroundingError(
                    f"the precondition of {format_value(action)} reads a value decided after the action is chosen",
                    inst.rule.loc,
                )
        parts.append(cond)
    return disj(*parts)


def lower_reward(ordered: Sequence[RuleInstances], conditions: Conditions, mode: RewardMode) -> Reward:
    """A reward term per applicable reward instance, in first-match order."""
    terms = []
    for _rid, rule, insts in _of_kind(ordered, REWARD):
        for inst in insts:
            value = head_value(inst)
            if not is_numeric(value) or isinstance(value, bool):
                raise GroundingError(f"the reward {format_value(value)} is not a number", rule.loc)
            cond = conditions.step(inst)
            if cond is None or cond == FALSE:
                continue
            terms.append(RewardTerm(cond, Const(_float(value, "reward", rule)), rule.loc))
    return Reward(mode, tuple(terms))


def terminal_reward(reward: Reward) -> Reward:
    """The reward of a stop state: HYPE computes it with no action, so an intermediate
    of the step (``effect:t``, whose rules read the action) is undefined there: its
    tests fail and their negations hold. ``reward`` itself when no term reads one."""
    if not any(r.layer is Layer.INTERM for t in reward.terms for r in refs(t.condition)):
        return reward
    terms = []
    for t in reward.terms:
        cond = _interm_undefined(t.condition)
        if cond != FALSE:
            terms.append(RewardTerm(cond, t.value, t.source))
    return Reward(reward.mode, tuple(terms))


def _interm_undefined(e: Expr) -> Expr:
    """``e`` where every intermediate is undefined."""
    if isinstance(e, Cmp):
        if any(isinstance(x, Ref) and x.layer is Layer.INTERM for x in (e.left, e.right)):
            return FALSE
        return e
    if isinstance(e, Defined):
        return FALSE if e.ref.layer is Layer.INTERM else e
    if isinstance(e, Not):
        inner = _interm_undefined(e.arg)
        return TRUE if inner == FALSE else FALSE if inner == TRUE else Not(inner)
    if isinstance(e, And):
        return conj(*(_interm_undefined(a) for a in e.args))
    if isinstance(e, Or):
        return disj(*(_interm_undefined(a) for a in e.args))
    if any(r.layer is Layer.INTERM for r in refs(e)):
        raise GroundingError("internal: a reward condition reads an intermediate in an unexpected form")
    return e


def lower_terminal(ordered: Sequence[RuleInstances], conditions: Conditions) -> Expr:
    """The disjunction of the ``stop`` conditions; they may read only the current state."""
    parts = []
    for _rid, rule, insts in _of_kind(ordered, STOP):
        for inst in insts:
            cond = conditions.step(inst)
            if cond is None:
                continue
            for r in refs(cond):
                if r.layer is not Layer.CUR:
                    raise GroundingError("stop:t reads a value decided after the action is chosen", rule.loc)
            parts.append(cond)
    return disj(*parts)


def max_value(ordered: Sequence[RuleInstances], static_max_value: float | None) -> float | None:
    """The first numeric ``maxV`` instance, else the static ``maxV`` fact, else None."""
    for _rid, rule, insts in _of_kind(ordered, MAXV):
        if insts:
            value = head_value(insts[0])
            if is_numeric(value) and not isinstance(value, bool):
                return _float(value, "maxV bound", rule)
    return static_max_value


def _float(value, what: str, rule: TimedRule) -> float:
    """A number as the float the model computes with; an integer past the float range is refused."""
    try:
        return float(value)
    except OverflowError:
        digits = len(str(abs(value)))
        raise GroundingError(f"the {what} is an integer of {digits} digits, too large for a float", rule.loc) from None
