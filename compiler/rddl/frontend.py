"""The RDDL front end: domain and instance text to the grounded IR.

The phases, each a module and a named timer (``symbio compile --timings``):

1. ``read``     :mod:`.rddl_read`    pyrddl (or pyRDDLGym's parser) to the AST
2. ``ground``   :mod:`.rddl_ground`  types, objects, non-fluents, ground variables
3. ``cpfs``     :mod:`.rddl_lift`    every cpf to a decision list with finite outcomes
4. ``domains``  :mod:`.rddl_domains` finite ranges of integer fluents
5. ``order``    intermediates and next-state variables in dependency order
6. ``reward``   additive reward terms, termination
7. ``actions``  :mod:`.rddl_actions` joint actions under max-nondef-actions and the preconditions

What RDDL means is kept: every state fluent needs a cpf (the CPD default is
``ERROR``) unless ``RddlOptions.persistence`` asks for generated frame
axioms (``PERSIST``, ``generated=True``); a cpf whose last branch keeps the
fluent's value (``else running(?x)``) becomes the author's own ``PERSIST``
default. Rewards are additive (``RewardMode.ADDITIVE``), split into their
top-level terms. Joint-action labels: see :mod:`.rddl_actions`.
"""

from __future__ import annotations

import dataclasses

from ...errors import GroundingError, Location
from . import ast as A
from ..ir.expr import FALSE, TRUE, Const, Expr, Layer, Ref, refs
from ..ir.model import (
    CPD,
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
from .actions import ActionVar, JointActions, state_bounds_for
from .domains import IntDomains, action_int_range
from .fold import ONE, as_const_number, mk_or, number
from .ground import PRIMITIVE, GroundFluent, Lowerer, Universe
from .lift import Lifter
from .read import read_program
from ..timers import phase


def compile_rddl(path: str, instance: str | None, options, timings: dict) -> tuple[Model, list[str]]:
    """Compile an RDDL domain (and instance) file to a :class:`~symbio.compiler.ir.Model`."""
    notes: list[str] = []
    with phase(timings, "read"):
        program = read_program(path, instance)
    files = [path] if instance is None else [path, instance]
    for f, reader in zip(files, program.readers):
        notes.append(f"read {f} with {reader}'s parser")
    builder = _Builder(program, options, notes, tuple(files))
    with phase(timings, "ground"):
        builder.ground()
    with phase(timings, "cpfs"):
        builder.cpfs()
    with phase(timings, "domains"):
        builder.domains()
    with phase(timings, "order"):
        builder.order()
    with phase(timings, "reward"):
        builder.reward_and_termination()
    with phase(timings, "actions"):
        builder.actions()
    return builder.model(), notes


class _Builder:
    def __init__(self, program: A.RDDLProgram, options, notes: list[str], files: tuple[str, ...]):
        self.program = program
        self.options = options
        self.notes = notes
        self.files = files

    # --- 2. ground ----------------------------------------------------------------------

    def ground(self):
        self.u = u = Universe(self.program)
        self.low = Lowerer(u)
        self.lift = Lifter(self.low, self.options.max_lifted_outcomes)
        d = self.program.domain
        if d.invariants:
            self.notes.append(f"{len(d.invariants)} state invariant(s) are assumptions about the states, not checked")
        observ = [pv.name for pv in d.pvariables if pv.kind == "observ-fluent"]
        if observ:
            self.notes.append(f"observ-fluents ({', '.join(observ)}) and their cpfs are left out: an MDP is"
                              " fully observed")
        if u.inline:
            self.notes.append(f"real-valued intermediate fluents ({', '.join(sorted(u.inline))}) are inlined"
                              " where they are read")

    # --- 3. cpfs ------------------------------------------------------------------------------

    def _rules_of(self, g: GroundFluent, layer: Layer):
        cpf = self.u.cpfs.get(g.name)
        if cpf is None:
            return None
        shown = f"{g}'" if layer is Layer.CUR else str(g)
        self.low.context, self.low.location = f"the cpf of {shown}", cpf.location
        env = dict(zip(cpf.params, g.args))
        return [(c, m) for c, m in self.lift.rules(cpf.expr, env)], cpf.location

    def cpfs(self):
        u = self.u
        self.interm_rules = []
        for g in u.interm:
            got = self._rules_of(g, Layer.INTERM)
            if got is None:
                raise GroundingError(f"the intermediate fluent {g.name} has no cpf", g.decl.location)
            self.interm_rules.append(got)
        self.state_rules = []
        missing = []
        for g in u.state:
            got = self._rules_of(g, Layer.CUR)
            if got is None:
                if not self.options.persistence:
                    raise GroundingError(
                        f"the state fluent {g.name} has no cpf; RDDL needs one for every state fluent"
                        " (--persistence lets a fluent without a cpf keep its value)", g.decl.location)
                missing.append(g.name)
            self.state_rules.append(got)
        if missing:
            names = sorted(set(missing))
            self.notes.append(f"generated frame axioms (keep the value) for the state fluents without a cpf:"
                              f" {', '.join(names)}")

    # --- 4. domains -----------------------------------------------------------------------

    def _fixed_domain(self, g: GroundFluent):
        r = g.decl.range
        if r == "bool":
            return (False, True)
        if r in PRIMITIVE:
            return None
        values = self.u.types[r]
        if not values:
            raise GroundingError(f"{g.name} has values of the empty type {r}", g.decl.location)
        return values

    def domains(self):
        u = self.u
        self.initial_values = self._initial_values()
        self.state_domains = [self._fixed_domain(g) for g in u.state]
        self.interm_domains = [self._fixed_domain(g) for g in u.interm]
        self.action_domains = [self._fixed_domain(g) for g in u.action]
        self.precondition_exprs = self._preconditions()
        for i, g in enumerate(u.action):
            if self.action_domains[i] is None:
                self.action_domains[i] = action_int_range(
                    i, [e for e, _ in self.precondition_exprs], str(g), g.decl.location,
                    self.options.max_int_values)
        rules, persist, initial, names = {}, {}, {}, {}
        for layer, grounds, domains, table in (
            (Layer.INTERM, u.interm, self.interm_domains, self.interm_rules),
            (Layer.CUR, u.state, self.state_domains, self.state_rules),
        ):
            for i, g in enumerate(grounds):
                if domains[i] is not None:
                    continue
                key = (layer, i)
                got = table[i]
                rules[key] = got[0] if got else []
                persist[key] = got is None
                names[key] = (str(g), g.decl.location)
                if layer is Layer.CUR:
                    initial[key] = self.initial_values[i]
        if not rules:
            return

        def fixed(key):
            layer, i = key
            if layer is Layer.ACTION:
                return self.action_domains[i]
            return (self.interm_domains if layer is Layer.INTERM else self.state_domains)[i]

        solved = IntDomains(rules, persist, initial, fixed, names,
                            self.options.max_int_values).solve()
        for (layer, i), dom in solved.items():
            (self.interm_domains if layer is Layer.INTERM else self.state_domains)[i] = dom

    def _initial_values(self) -> list:
        u = self.u
        values = {(g.name, g.args): u.default_value(g.decl) for g in u.state}
        for init in self.program.instance.init_state:
            decl = u.decls.get(init.fluent)
            if decl is None or decl.kind != "state-fluent":
                what = "undeclared" if decl is None else f"a {decl.kind}"
                raise GroundingError(f"init-state gives a value to {init.fluent}, which is {what}", init.location)
            args = u.check_args(decl, init.args, init.location)
            values[(decl.name, args)] = u.coerce(init.value, decl, init.location)
        return [values[(g.name, g.args)] for g in u.state]

    def _preconditions(self) -> list[tuple[Expr, Location | None]]:
        d = self.program.domain
        out = []
        for kind, formulas in (("action precondition", d.preconditions), ("state-action constraint", d.constraints)):
            for f in formulas:
                self.low.context, self.low.location = f"an {kind}" if kind[0] == "a" else f"a {kind}", f.location
                e = self.low.lower(f.expr, {})
                if any(r.layer in (Layer.NEXT, Layer.INTERM) for r in refs(e)):
                    self.low.fail("preconditions read the current state and the action only")
                out.append((e, f.location))
        return out

    # --- 5. order -------------------------------------------------------------------------------

    def order(self):
        u = self.u
        interm_deps = [self._deps(r, Layer.INTERM) for r in self.interm_rules]
        state_deps = [self._deps(r, Layer.NEXT) if r else set() for r in self.state_rules]
        levels = [(g.decl.level or 1) for g in u.interm]
        interm_order = _topological(len(u.interm), interm_deps, [str(g) for g in u.interm],
                                    key=lambda i: (levels[i], i), what="intermediate fluents")
        state_order = _topological(len(u.state), state_deps, [str(g) + "'" for g in u.state],
                                   key=lambda i: i, what="next-state fluents")
        self.interm_order, self.state_order = interm_order, state_order
        if interm_order == list(range(len(interm_order))) and state_order == list(range(len(state_order))):
            self.remap = None
            return
        new_interm = {old: new for new, old in enumerate(interm_order)}
        new_state = {old: new for new, old in enumerate(state_order)}
        self.remap = {Layer.INTERM: new_interm, Layer.CUR: new_state, Layer.NEXT: new_state}

    @staticmethod
    def _deps(got, layer: Layer) -> set[int]:
        rules, _ = got
        out = set()
        for c, m in rules:
            for e in (c, *(x for pv in m for x in pv)):
                out.update(r.index for r in refs(e) if r.layer is layer)
        return out

    def _mapped(self, e: Expr) -> Expr:
        return e if self.remap is None else _remap(e, self.remap)

    # --- 6. reward and termination ---------------------------------------------------------------

    def reward_and_termination(self):
        d, inst = self.program.domain, self.program.instance
        terms: list[RewardTerm] = []
        if d.reward is not None:
            self.low.context, self.low.location = "the reward", d.reward_location
            terms = self.lift.reward_terms(d.reward, {})
        constant = sum(float(as_const_number(t.value)) for t in terms
                       if t.condition == TRUE and as_const_number(t.value) is not None)
        terms = [t for t in terms if not (t.condition == TRUE and as_const_number(t.value) is not None)]
        if constant:
            terms.append(RewardTerm(TRUE, number(constant), d.reward_location))
        self.reward_terms = [RewardTerm(self._mapped(t.condition), self._mapped(t.value), t.source) for t in terms]
        conditions = []
        for f in d.terminals + ((A.Formula(inst.terminate_when, inst.location),) if inst.terminate_when else ()):
            self.low.context, self.low.location = "the termination condition", f.location
            e = self.low.lower(f.expr, {})
            if any(r.layer is not Layer.CUR for r in refs(e)):
                self.low.fail("a termination condition reads the current state only")
            conditions.append(e)
        self.terminal = self._mapped(mk_or(*conditions)) if conditions else FALSE

    # --- 7. actions ------------------------------------------------------------------------------

    def actions(self):
        u = self.u
        avars = []
        for g, dom in zip(u.action, self.action_domains):
            default = u.default_value(g.decl)
            if default not in dom:
                raise GroundingError(f"the default {default} of the action fluent {g.name} is outside its range",
                                     g.decl.location)
            avars.append(ActionVar(g.name, g.args, tuple(dom), dom.index(default)))
        state_domains = self.state_domains

        def domain_of(ref: Ref):
            if ref.layer in (Layer.CUR, Layer.NEXT):
                return state_domains[ref.index]
            return self.interm_domains[ref.index]

        limit = self.options.max_joint_actions
        inst = self.program.instance
        enumerator = JointActions(avars, self.precondition_exprs, inst.max_nondef_actions, limit,
                                  state_bounds_for(domain_of), f"instance {inst.name}")
        actions = enumerator.enumerate()
        self.joint_actions = [dataclasses.replace(a, precondition=self._mapped(a.precondition), source=inst.location)
                              for a in actions]
        self.avars = avars

    # --- the model ------------------------------------------------------------------------------------

    def _variable(self, g: GroundFluent, domain) -> Variable:
        r = g.decl.range
        vtype = VarType.BOOL if r == "bool" else VarType.INT if r == "int" else VarType.ENUM
        return Variable(g.atom, tuple(domain), vtype, g.decl.location)

    def _value(self, e: Expr, var: Variable, location) -> Expr:
        """An outcome value as the variable's type wants it (RDDL writes 1 for true, 2.0 for 2)."""
        if not isinstance(e, Const):
            return e
        v = e.value
        if var.type is VarType.BOOL and not isinstance(v, bool) and as_const_number(e) in (0, 1):
            return Const(bool(v))
        if var.type is VarType.INT and isinstance(v, float) and v.is_integer():
            return Const(int(v))
        if v not in var.domain or isinstance(v, bool) != (var.type is VarType.BOOL):
            raise GroundingError(f"{self.low.context} gives {var} the value {v!r}, which is not one of its values",
                                 location)
        return e

    def _cpd(self, got, var: Variable, layer: Layer, index: int) -> CPD:
        if got is None:
            return CPD((), Default(DefaultKind.PERSIST, generated=True, source=var.source))
        rules, location = got
        built: list[tuple[Expr, tuple]] = []
        for cond, mixture in rules:
            cond = self._mapped(cond)
            if cond == FALSE:
                continue
            outcomes = tuple(
                Outcome(self._mapped(p), self._value(self._mapped(v), var, location))
                for p, v in mixture if p != Const(0)
            )
            if built and built[-1][1] == outcomes:
                built[-1] = (mk_or(built[-1][0], cond), outcomes)
            else:
                built.append((cond, outcomes))
            if cond == TRUE or built[-1][0] == TRUE:
                break
        default = Default(DefaultKind.ERROR, source=location)
        keep = (Outcome(ONE, Ref(Layer.CUR, index)),)
        if layer is Layer.CUR and built and built[-1][0] == TRUE and built[-1][1] == keep:
            built.pop()
            default = Default(DefaultKind.PERSIST, source=location)
        return CPD(tuple(Rule(c, Categorical(o), location) for c, o in built), default)

    def model(self) -> Model:
        u = self.u
        inst = self.program.instance
        so, io = self.state_order, self.interm_order
        state_vars = tuple(self._variable(u.state[i], self.state_domains[i]) for i in so)
        interm_vars = tuple(self._variable(u.interm[i], self.interm_domains[i]) for i in io)
        action_vars = tuple(self._variable(g, a.domain) for g, a in zip(u.action, self.avars))
        interm_cpds = []
        for new, old in enumerate(io):
            g = u.interm[old]
            self.low.context = f"the cpf of {g}"
            interm_cpds.append(self._cpd(self.interm_rules[old], interm_vars[new], Layer.INTERM, new))
        next_cpds = []
        for new, old in enumerate(so):
            self.low.context = f"the cpf of {u.state[old]}'"
            next_cpds.append(self._cpd(self.state_rules[old], state_vars[new], Layer.CUR, new))
        initial = tuple(self.initial_values[i] for i in so)
        for var, v in zip(state_vars, initial):
            if v not in var.domain:
                raise GroundingError(f"the initial value {v!r} of {var} is not one of its values", var.source)
        info = (
            ("state_fluents", len(state_vars)),
            ("interm_fluents", len(interm_vars)),
            ("action_fluents", len(action_vars)),
            ("joint_actions", len(self.joint_actions)),
            ("max_nondef_actions", inst.max_nondef_actions),
            ("readers", self.program.readers),
        )
        return Model(
            name=inst.name,
            language="rddl",
            state_vars=state_vars,
            action_vars=action_vars,
            actions=tuple(self.joint_actions),
            next_cpds=tuple(next_cpds),
            reward=Reward(RewardMode.ADDITIVE, tuple(self.reward_terms)),
            initial=(InitialState(1.0, initial),),
            discount=inst.discount,
            horizon=inst.horizon,
            interm_vars=interm_vars,
            interm_cpds=tuple(interm_cpds),
            terminal=self.terminal,
            sources=self.files,
            info=info,
        )


def _topological(n: int, deps: list[set[int]], names: list[str], key, what: str) -> list[int]:
    """Indices in an order where every variable comes after those it reads (stable by ``key``)."""
    order, placed = [], set()
    pending = sorted(range(n), key=key)
    while pending:
        progress = False
        rest = []
        for i in pending:
            if deps[i] - {i} <= placed:
                order.append(i)
                placed.add(i)
                progress = True
            else:
                rest.append(i)
        if not progress:
            cycle = ", ".join(names[i] for i in rest[:4])
            raise GroundingError(f"the {what} {cycle} depend on each other in a cycle")
        pending = rest
    return order


def _remap(e: Expr, maps: dict) -> Expr:
    """``e`` with every ``Ref`` renumbered by ``maps[layer]``."""
    if isinstance(e, Ref):
        m = maps.get(e.layer)
        return e if m is None else Ref(e.layer, m[e.index])
    if isinstance(e, Const):
        return e
    changes = {}
    for f in dataclasses.fields(e):
        v = getattr(e, f.name)
        if isinstance(v, tuple):
            changes[f.name] = tuple(_remap(x, maps) for x in v)
        elif hasattr(v, "__dataclass_fields__"):
            changes[f.name] = _remap(v, maps)
    return dataclasses.replace(e, **changes)


__all__ = ["compile_rddl"]
