"""The last step of the RDDL front end: the phases' results to one :class:`~symbio.compiler.ir.Model`.

Variables and CPDs are laid out in the dependency order of :mod:`.order`.
A decision list becomes a CPD: impossible rules are dropped, neighbouring
rules with equal outcomes merge, and a last rule that keeps the fluent's
value (``else running(?x)``) becomes the author's own ``PERSIST`` default; a
state fluent without a cpf gets a generated one (``generated=True``); any
other cpf ends in RDDL's ``ERROR`` default. Outcome values are checked
against the variable's values and written as its type wants them.
"""

from __future__ import annotations

from ...errors import GroundingError, Location
from . import ast as A
from ..ir.expr import FALSE, TRUE, Const, Expr, Layer, Ref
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
    Rule,
    Variable,
    VarType,
)
from ..ir.values import Value
from .action_space import Actions
from .cpfs import CpfRules, Cpfs
from .domains import Domains
from .fold import ONE, as_const_number, mk_or
from .ground import GroundFluent, Universe
from .order import Order
from .reward import RewardPart


def assemble(program: A.RDDLProgram, files: tuple[str, ...], u: Universe, cpfs: Cpfs, domains: Domains,
             order: Order, reward: RewardPart, actions: Actions) -> Model:
    """The model of ``program`` (read from ``files``) from the results of its phases."""
    inst = program.instance
    so, io = order.state_order, order.interm_order
    state_vars = tuple(_variable(u.state[i], domains.state[i]) for i in so)
    interm_vars = tuple(_variable(u.interm[i], domains.interm[i]) for i in io)
    action_vars = tuple(_variable(g, a.domain) for g, a in zip(u.action, actions.avars))
    interm_cpds = tuple(
        _cpd(cpfs.interm_rules[old], interm_vars[new], Layer.INTERM, new, order, f"the cpf of {u.interm[old]}")
        for new, old in enumerate(io))
    next_cpds = tuple(
        _cpd(cpfs.state_rules[old], state_vars[new], Layer.CUR, new, order, f"the cpf of {u.state[old]}'")
        for new, old in enumerate(so))
    initial = tuple(domains.initial[i] for i in so)
    for var, v in zip(state_vars, initial):
        if v not in var.domain:
            raise GroundingError(f"the initial value {v!r} of {var} is not one of its values", var.source)
    info = (
        ("state_fluents", len(state_vars)),
        ("interm_fluents", len(interm_vars)),
        ("action_fluents", len(action_vars)),
        ("joint_actions", len(actions.joint)),
        ("max_nondef_actions", inst.max_nondef_actions),
        ("readers", program.readers),
    )
    return Model(
        name=inst.name,
        language="rddl",
        state_vars=state_vars,
        action_vars=action_vars,
        actions=actions.joint,
        next_cpds=next_cpds,
        reward=Reward(RewardMode.ADDITIVE, reward.terms),
        initial=(InitialState(1.0, initial),),
        discount=inst.discount,
        horizon=inst.horizon,
        interm_vars=interm_vars,
        interm_cpds=interm_cpds,
        terminal=reward.terminal,
        sources=files,
        terminal_source=reward.terminal_source,
        invariants=reward.invariants,
        info=info,
    )


def _variable(g: GroundFluent, domain: tuple[Value, ...]) -> Variable:
    r = g.decl.range
    vtype = VarType.BOOL if r == "bool" else VarType.INT if r == "int" else VarType.ENUM
    return Variable(g.atom, tuple(domain), vtype, g.decl.location)


def _cpd(got: CpfRules | None, var: Variable, layer: Layer, index: int, order: Order, context: str) -> CPD:
    """The CPD of ``var`` (at ``index`` of ``layer``) from its decision list; ``context`` names the cpf."""
    if got is None:
        return CPD((), Default(DefaultKind.PERSIST, generated=True, source=var.source))
    location = got.location
    built: list[tuple[Expr, tuple]] = []
    for cond, mixture in got.rules:
        cond = order.renumber(cond)
        if cond == FALSE:
            continue
        outcomes = tuple(
            Outcome(order.renumber(p), _value(order.renumber(v), var, location, context))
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


def _value(e: Expr, var: Variable, location: Location | None, context: str) -> Expr:
    """An outcome value as the variable's type wants it (RDDL writes 1 for true, 2.0 for 2)."""
    if not isinstance(e, Const):
        return e
    v = e.value
    if var.type is VarType.BOOL and not isinstance(v, bool) and as_const_number(e) in (0, 1):
        return Const(bool(v))
    if var.type is VarType.INT and isinstance(v, float) and v.is_integer():
        return Const(int(v))
    if v not in var.domain or isinstance(v, bool) != (var.type is VarType.BOOL):
        raise GroundingError(f"{context} gives {var} the value {v!r}, which is not one of its values", location)
    return e
