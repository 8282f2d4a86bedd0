"""Small hand-built IR models whose values can be worked out on paper."""

from __future__ import annotations

from symbio.compiler.ir.expr import TRUE, And, Const, Layer, Ref, eq
from symbio.compiler.ir.model import (
    CPD,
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

POS = Ref(Layer.CUR, 0)
ACT = Ref(Layer.ACTION, 0)


def corridor(p_move: float = 0.8, horizon: int | None = 3, discount: float = 1.0) -> Model:
    """pos in {a, b, goal}: ``move`` advances with p_move (cost 1), ``wait`` costs 2.

    ``goal`` is terminal and pays 10. The frame axiom (PERSIST) keeps pos when
    no rule matches (``wait``, and a failed move is written as an outcome).
    """
    pos = Variable("pos", ("a", "b", "goal"), VarType.ENUM)
    action = Variable("action", ("move", "wait"), VarType.ENUM)
    rules = (
        Rule(And((eq(ACT, "move"), eq(POS, "a"))),
             Categorical((Outcome(Const(p_move), Const("b")), Outcome(Const(1 - p_move), Const("a"))))),
        Rule(And((eq(ACT, "move"), eq(POS, "b"))),
             Categorical((Outcome(Const(p_move), Const("goal")), Outcome(Const(1 - p_move), Const("b"))))),
    )
    return Model(
        name="corridor",
        language="ir",
        state_vars=(pos,),
        action_vars=(action,),
        actions=(Action("move", (0,), TRUE), Action("wait", (1,), TRUE)),
        next_cpds=(CPD(rules, Default(DefaultKind.PERSIST, generated=True)),),
        reward=Reward(RewardMode.FIRST_MATCH, (
            RewardTerm(eq(ACT, "move"), Const(-1.0)),
            RewardTerm(TRUE, Const(-2.0)),
        )),
        initial=(InitialState(1.0, ("a",)),),
        discount=discount,
        horizon=horizon,
        terminal=eq(POS, "goal"),
        terminal_reward=Reward(RewardMode.FIRST_MATCH, (RewardTerm(TRUE, Const(10.0)),)),
    )
