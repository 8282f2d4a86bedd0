"""Lowering ground DDC instances to the IR.

Every ground instance becomes an IR entry: a :class:`~symbio.compiler.ir.Rule`
of its variable's decision list (in first-match order: clause order, then
the Prolog order of the body's solutions), a precondition disjunct of its
action, a reward term, a terminal disjunct. Value tests become comparisons
on the variable's layer (``x:t`` reads the state or an intermediate, ``x:t+1``
a next-state value decided earlier); negations are grounded over the
reachable values and become ``Not(Or(...))``. The root state is what the
variables' ``t+1`` rules give at the real step: observations known, no
previous state, no action (DDC.md section 4).
"""

from __future__ import annotations

import numpy as np

from ...errors import GroundingError, ModelError
from .dist import distribution
from .prolog.bridge import to_value
from .prolog.engine import Env
from .frame import FrameDeclarations, default_for
from .ground import Grounding, Instance, PythonGrounder, head_value
from .options import DdcOptions
from .rules import (
    ADM,
    MAXV,
    NEXT,
    PRIOR,
    REWARD,
    STEP,
    STOP,
    T,
    ActionTest,
    Negation,
    ObsTest,
    NormalisedProgram,
    StaticGoal,
    TimedRule,
    ValueTest,
)
from ..ir.expr import FALSE, TRUE, Cmp, Const, Expr, Layer, Not, Ref, conj, disj, refs
from ..ir.model import (
    CPD,
    UNDEF,
    Action,
    Categorical,
    Default,
    DefaultKind,
    InitialState,
    Model,
    Outcome,
    Reward,
    RewardMode,
    RewardTerm,
    Rule,
    Variable,
    VarType,
)
from .ground import literal_terms
from .rules import literals, term_variables
from .prolog.terms import Var, to_text
from ..ir.values import Value, format_value, is_numeric, sort_key


class _Lowering:
    def __init__(self, rules, grounding: Grounding, py: PythonGrounder, interm_heads: set, observations,
                 decl: FrameDeclarations, reward_mode: RewardMode, name: str, sources, settings):
        self.rules = rules
        self.g = grounding
        self.reach = grounding.reach
        self.py = py
        self.interm_heads = interm_heads
        self.observations = observations  # tuple of Observation (key/value terms and locs)
        self.decl = decl
        self.reward_mode = reward_mode
        self.name = name
        self.sources = sources
        self.settings = settings
        self.read_observations: set = set()
        self._negations: dict = {}
        self._negation_free: dict = {}

    # --- variables ---------------------------------------------------------------

    def variables(self):
        state, interm = {}, {}
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind not in (NEXT, PRIOR, STEP):
                continue
            for inst in insts:
                var = head_value(inst)
                table = interm if rule.kind == STEP else state
                table.setdefault(var, rule.loc)
        both = set(state) & set(interm)
        if both:
            var = next(iter(both))
            raise GroundingError(
                f"{format_value(var)} has both t+1 rules and per-step rules that read the action;"
                " symbio cannot tell whether it is state or an effect of the step",
                state[var],
            )
        self.state_loc, self.interm_loc = state, interm
        return list(state), list(interm)

    def _ordered(self):
        return sorted(self.g.instances.items(), key=lambda kv: (self.rules[kv[0]].clause, kv[0]))

    def _domain(self, var: Value) -> tuple:
        """Values in the standard order of terms: the same whichever grounder ran.

        A declared default value (``symbio_default``) is one of them.
        """
        values = list(self.reach.sorted_values(var)) if var in self.reach.values else []
        default = self.defaults.get(var)
        if default is not None and default.kind is DefaultKind.VALUE and default.value not in values:
            values = sorted(values + [default.value], key=sort_key)
        return tuple(values)

    # --- conditions -------------------------------------------------------------------

    def condition(self, inst: Instance, root: bool) -> Expr | None:
        """The IR condition of an instance; None when it can never apply here."""
        return self._path_condition(inst.path, inst, root)

    def _path_condition(self, path, inst, root: bool) -> Expr | None:
        parts = []
        for lit in path:
            c = self._literal(lit, inst, root)
            if c is None:
                return None
            parts.append(c)
        return conj(*parts)

    def _literal(self, lit, inst, root: bool) -> Expr | None:
        """``inst`` grounds terms: an Instance, or a live Env (inside negations)."""
        if isinstance(lit, StaticGoal):
            return TRUE
        ground = inst.value_of if isinstance(inst, Instance) else (lambda t: to_value(inst.resolve(t)))
        env = inst.env if isinstance(inst, Instance) else inst
        if isinstance(lit, ValueTest):
            var = ground(lit.var)
            value = ground(lit.value)
            ref = self._ref(var, lit.time, root, lit.loc)
            if ref is None:
                return FALSE
            dom = self._domain(var)
            return Cmp("==", ref, Const(value)) if value in dom else FALSE
        if isinstance(lit, ActionTest):
            if root:
                return FALSE
            action = ground(lit.action)
            return Cmp("==", Ref(Layer.ACTION, 0), Const(action)) if action in self.action_index else FALSE
        if isinstance(lit, ObsTest):
            if not root:
                return None
            self.read_observations.add((ground(lit.key), ground(lit.value)))
            return TRUE
        if isinstance(lit, Negation):
            # many instances share one instantiation of a negation: ground it once
            free = self._negation_vars(lit)
            key = (id(lit), root, tuple(to_text(env.resolve(Var(v))) for v in free))
            hit = self._negations.get(key)
            if hit is not None:
                return hit
            inner = []
            bound = {v: env.resolve(Var(v)) for v in free}
            outer = Env({v: t for v, t in bound.items() if not (isinstance(t, Var) and t.name == v)})
            for env2, _rank, path2 in self.py.solutions(lit.body, outer, self.reach):
                c = self._path_condition(path2, env2, root)
                if c is not None and c != FALSE:
                    inner.append(c)
                    if c == TRUE:
                        break
            out = Not(disj(*inner)) if inner else TRUE
            self._negations[key] = out
            return out
        raise GroundingError(f"internal: cannot lower {lit!r}", lit.loc)

    def _negation_vars(self, lit: Negation) -> tuple[str, ...]:
        hit = self._negation_free.get(id(lit))
        if hit is None:
            names: dict = {}
            for inner in literals(lit.body):
                for t in literal_terms(inner):
                    term_variables(t, names)
            hit = self._negation_free[id(lit)] = tuple(names)
        return hit

    def _ref(self, var: Value, time: str, root: bool, loc) -> Ref | None:
        if time == T:
            if root:
                return None  # the real step has no previous state
            if var in self.state_index:
                return Ref(Layer.CUR, self.state_index[var])
            if var in self.interm_index:
                return Ref(Layer.INTERM, self.interm_index[var])
            return None
        if var in self.state_index:
            return Ref(Layer.NEXT, self.state_index[var])
        if var in self.interm_index:
            raise GroundingError(f"{format_value(var)}:t+1 is read, but it is a per-step variable of step t", loc)
        return None

    def _categorical(self, inst: Instance) -> Categorical:
        pairs = distribution(inst.resolve(inst.rule.dist), inst.rule)
        return Categorical(tuple(Outcome(Const(p), Const(v)) for p, v in pairs))

    # --- the model ------------------------------------------------------------------------

    def run(self) -> Model:
        state_vars, interm_vars = self.variables()
        shifted = self.settings["shifted_heads"]
        self.defaults = {v: default_for(v, _indicator(v) in shifted, self.decl, self.state_loc[v]) for v in state_vars}
        self.defaults.update({v: default_for(v, True, self.decl, self.interm_loc[v]) for v in interm_vars})
        self.actions = self._actions()
        self.action_index = {a: i for i, a in enumerate(self.actions)}
        # provisional indices; the evaluation order is fixed below
        self.state_index = {v: i for i, v in enumerate(state_vars)}
        self.interm_index = {v: i for i, v in enumerate(interm_vars)}
        next_rules, root_rules = self._state_rules(state_vars)
        interm_rules = self._interm_rules(interm_vars)
        state_order = _evaluation_order(state_vars, next_rules, root_rules, Layer.NEXT, self.state_loc)
        interm_order = _evaluation_order(interm_vars, interm_rules, {}, Layer.INTERM, self.interm_loc)
        if state_order != list(range(len(state_vars))) or interm_order != list(range(len(interm_vars))):
            state_vars = [state_vars[i] for i in state_order]
            interm_vars = [interm_vars[i] for i in interm_order]
            self.state_index = {v: i for i, v in enumerate(state_vars)}
            self.interm_index = {v: i for i, v in enumerate(interm_vars)}
            next_rules, root_rules = self._state_rules(state_vars)
            interm_rules = self._interm_rules(interm_vars)

        s_vars = tuple(
            Variable(v, self._domain(v), VarType.ENUM, self.state_loc[v]) for v in state_vars
        )
        i_vars = tuple(Variable(v, self._domain(v), VarType.ENUM, self.interm_loc[v]) for v in interm_vars)
        for var in s_vars + i_vars:
            if not var.domain:
                raise GroundingError(f"{var} can never take a value (no rule for it is ever applicable)", var.source)
        next_cpds = tuple(CPD(tuple(next_rules[v]), self.defaults[v]) for v in state_vars)
        interm_cpds = tuple(CPD(tuple(interm_rules[v]), self.defaults[v]) for v in interm_vars)
        action_var = Variable("action", tuple(self.actions), VarType.ENUM)
        actions = tuple(
            Action(a, (i,), self.preconditions[a], self.action_locs[a]) for i, a in enumerate(self.actions)
        )
        reward = self._reward()
        terminal = self._terminal()
        model = Model(
            name=self.name,
            language="ddc",
            state_vars=s_vars,
            action_vars=(action_var,),
            actions=actions,
            next_cpds=next_cpds,
            reward=reward,
            initial=(InitialState(1.0, tuple(UNDEF for _ in s_vars)),),
            discount=self.settings["discount"],
            horizon=self.settings["horizon"],
            interm_vars=i_vars,
            interm_cpds=interm_cpds,
            terminal=terminal,
            terminal_reward=reward,
            max_value=self._max_value(),
            sources=tuple(self.sources),
            info=tuple(self.settings["info"]),
        )
        initial = self._root(model, root_rules, state_vars)
        self._check_observations()
        from dataclasses import replace

        return replace(model, initial=initial)

    def _state_rules(self, state_vars):
        next_rules = {v: [] for v in state_vars}
        root_rules = {v: [] for v in state_vars}
        keyed_next, keyed_root = [], []
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind not in (NEXT, PRIOR):
                continue
            for k, inst in enumerate(insts):
                var = head_value(inst)
                if var not in next_rules:
                    continue
                dist = None
                if rule.kind == NEXT:
                    cond = self.condition(inst, root=False)
                    if cond is not None and cond != FALSE:
                        dist = self._categorical(inst)
                        keyed_next.append(((rule.late, rule.clause, rid, k), var, Rule(cond, dist, rule.loc)))
                group = 2 if rule.late else (1 if rule.kind == PRIOR else 0)
                rcond = self.condition(inst, root=True)
                if rcond is not None and rcond != FALSE:
                    dist = dist or self._categorical(inst)
                    keyed_root.append(((group, rule.clause, rid, k), var, Rule(rcond, dist, rule.loc)))
        for _key, var, rule in sorted(keyed_next, key=lambda x: x[0]):
            next_rules[var].append(rule)
        for _key, var, rule in sorted(keyed_root, key=lambda x: x[0]):
            root_rules[var].append(rule)
        return next_rules, root_rules

    def _interm_rules(self, interm_vars):
        out = {v: [] for v in interm_vars}
        keyed = []
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind != STEP:
                continue
            for k, inst in enumerate(insts):
                var = head_value(inst)
                cond = self.condition(inst, root=False)
                if cond is not None and cond != FALSE:
                    keyed.append(((rule.clause, rid, k), var, Rule(cond, self._categorical(inst), rule.loc)))
        for _key, var, rule in sorted(keyed, key=lambda x: x[0]):
            out[var].append(rule)
        return out

    def _actions(self):
        actions, conds, locs = [], {}, {}
        self.action_index = {}
        pending = []
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind != ADM:
                continue
            for inst in insts:
                a = head_value(inst)
                if a not in conds:
                    actions.append(a)
                    conds[a] = []
                    locs[a] = rule.loc
                pending.append((a, inst))
        self.action_index = {a: i for i, a in enumerate(actions)}
        # conditions need the state indices: computed lazily in run() order
        self._pending_adm = pending
        self.action_locs = locs
        self._action_list = actions
        self.preconditions = _LazyPreconditions(self)
        if not actions:
            raise GroundingError("the domain has no applicable action (no adm(action(A)):t clause ever holds)")
        return actions

    def precondition(self, action) -> Expr:
        parts = []
        for a, inst in self._pending_adm:
            if a != action:
                continue
            cond = self.condition(inst, root=False)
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

    def _reward(self) -> Reward:
        terms = []
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind != REWARD:
                continue
            for inst in insts:
                value = head_value(inst)
                if not is_numeric(value) or isinstance(value, bool):
                    raise GroundingError(f"the reward {format_value(value)} is not a number", rule.loc)
                cond = self.condition(inst, root=False)
                if cond is None or cond == FALSE:
                    continue
                terms.append(RewardTerm(cond, Const(float(value)), rule.loc))
        return Reward(self.reward_mode, tuple(terms))

    def _terminal(self) -> Expr:
        parts = []
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind != STOP:
                continue
            for inst in insts:
                cond = self.condition(inst, root=False)
                if cond is None:
                    continue
                for r in refs(cond):
                    if r.layer is not Layer.CUR:
                        raise GroundingError("stop:t reads a value decided after the action is chosen", rule.loc)
                parts.append(cond)
        return disj(*parts)

    def _max_value(self):
        for rid, insts in self._ordered():
            rule = self.rules[rid]
            if rule.kind == MAXV and insts:
                value = head_value(insts[0])
                if is_numeric(value) and not isinstance(value, bool):
                    return float(value)
        return self.settings.get("static_max_value")

    # --- the root state ----------------------------------------------------------------

    def _root(self, model: Model, root_rules, state_vars) -> tuple[InitialState, ...]:
        from ..mdp.evaluate import Batch, Compiler, CPDEvaluator, Tables
        from ..mdp.flatten import branch_on

        tables = Tables(model)
        compiler = Compiler(tables)
        n = len(state_vars)

        def describe(batch, row):
            return "the real step"

        cur = np.array([[len(v.domain) for v in model.state_vars]], dtype=np.int64)
        batch = Batch(cur, None, np.zeros((1, len(model.interm_vars)), np.int64), np.zeros((1, n), np.int64))
        base, prob = np.zeros(1, dtype=np.int64), np.ones(1)
        for j, var in enumerate(state_vars):
            cpd = CPD(tuple(root_rules[var]), Default(DefaultKind.UNDEF))
            ev = CPDEvaluator(compiler, cpd, tables.state[j], Layer.NEXT, j, describe)
            try:
                batch, base, prob = branch_on(ev, batch, base, prob, Layer.NEXT, j)
            except ModelError as exc:
                raise GroundingError(f"at the real step: {exc.message}", exc.location) from None
        merged: dict[tuple, float] = {}
        for row, p in zip(batch.nxt, prob):
            key = tuple(int(x) for x in row)
            merged[key] = merged.get(key, 0.0) + float(p)
        out = []
        for key, p in merged.items():
            values = tuple(UNDEF if k == len(v.domain) else v.domain[k] for v, k in zip(model.state_vars, key))
            for var, cpd, value in zip(model.state_vars, model.next_cpds, values):
                if value is UNDEF and cpd.default.kind is not DefaultKind.UNDEF:
                    raise GroundingError(
                        f"the real step gives {var} no value: no observation or prior sets it"
                        + self._hint(var.name),
                        var.source,
                    )
            out.append(InitialState(p, values))
        total = sum(i.prob for i in out)
        if abs(total - 1.0) > 1e-12 and out:
            out = [InitialState(i.prob / total, i.values) for i in out]
        return tuple(out)

    def _hint(self, var: Value) -> str:
        return observation_hint(self.rules, var)

    def _check_observations(self):
        for obs in self.observations:
            key = (to_value(obs.key), to_value(obs.value))
            if key not in self.read_observations:
                raise GroundingError(
                    f"no rule reads the observation {to_text(obs.key)} ~= {to_text(obs.value)}"
                    " (a typo in its name, or a value no observation rule accepts?)",
                    obs.loc,
                )


def observation_hint(rules, var: Value) -> str:
    """``; observe KEY?`` when an observation-copy rule would give ``var`` a value."""
    from .prolog.bridge import from_value
    from .prolog.engine import unify as _unify

    for rule in rules:
        if rule.kind != NEXT:
            continue
        for lit in rule.body:
            if isinstance(lit, ObsTest):
                env = Env()
                if _unify(rule.head, from_value(var), env):
                    return f"; observe {to_text(env.resolve(lit.key))}?"
    return ""


class _LazyPreconditions(dict):
    def __init__(self, lowering: _Lowering):
        super().__init__()
        self.lowering = lowering

    def __missing__(self, action):
        value = self[action] = self.lowering.precondition(action)
        return value


def _indicator(var: Value) -> str:
    from ..ir.values import Compound

    if isinstance(var, Compound):
        return f"{var.functor}/{len(var.args)}"
    return f"{var}/0"


def _evaluation_order(variables, rules_by_var, root_rules_by_var, layer: Layer, locs) -> list[int]:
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
                                f"{format_value(var)} reads its own value of the same step", rule.source
                            )
    order, done, visiting = [], set(), []

    def visit(i):
        if i in done:
            return
        if i in visiting:
            cycle = visiting[visiting.index(i):] + [i]
            names = " -> ".join(format_value(variables[k]) for k in cycle)
            raise GroundingError(f"the next-state values depend on each other in a cycle: {names}",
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


def lower(spec: NormalisedProgram, grounding: Grounding, observations, options: DdcOptions) -> Model:
    """The IR model of a grounded DDC program, its root state from ``observations``."""
    decl = FrameDeclarations(spec.defaults, spec.undefined, generate=options.frame_axioms)
    reward_mode = RewardMode.ADDITIVE if options.reward_mode == "additive" else RewardMode.FIRST_MATCH
    settings = {
        "discount": spec.discount,
        "horizon": spec.horizon,
        "shifted_heads": spec.shifted,
        "static_max_value": spec.static_max_value,
        "info": (
            ("clauses", spec.n_timed),
            ("frame_rules_written", spec.frame_rules),
            ("ground_instances", sum(len(v) for v in grounding.instances.values())),
        ),
    }
    return _Lowering(spec.rules, grounding, PythonGrounder(spec.engine), spec.interm, observations, decl,
                     reward_mode, spec.name, spec.sources, settings).run()
