"""A help-type IR domain for the HYPE tests and benchmark: fetch a coke, or ask.

A miniature of the seed paper's mission domain, written straight in the IR
(so it needs no DDC front end) and scalable: a robot fetches a coke for the
requester (the first person); it can grasp the coke itself (unreliable,
expensive), or ask a person in its region to fetch it (that person walks to
the coke, picks it up, walks to the robot) and receive it; it delivers the
coke to the requester. The mission ends when the requester has the coke and
no request is open (as in the paper's domain: a requester who was asked to
fetch it must still hand it over). With ``wander > 0`` the persons who are not helping
walk to the next region with that probability each step, so the reachable
state space grows as regions^persons: the factored-mode benchmark.

The tests in this module pin the domain's own facts (it validates, its size,
the actions value iteration picks in the paper's situations).
"""

from __future__ import annotations

from symbio.compiler.ir.expr import TRUE, Cmp, Const, Layer, Ref, conj, eq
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
from symbio.compiler.ir.values import Compound

BASE_REGIONS = ("sofa", "bed", "kitchen_table")
BASE_PERSONS = ("robert", "lynda", "melanie")

ACT = Ref(Layer.ACTION, 0)


def _names(base, n, prefix):
    return tuple(base[:n]) + tuple(f"{prefix}{i}" for i in range(len(base), n))


def mission_model(persons: int = 3, regions: int = 3, wander: float = 0.0, robot="bed", coke="kitchen_table",
                  have="none", asked="none", places=None, horizon: int = 10, discount: float = 0.9) -> Model:
    """The coke mission; ``places`` maps persons to regions (default: robert at
    bed, lynda at the kitchen table, melanie on the sofa, the others cycling)."""
    R = _names(BASE_REGIONS, regions, "region")
    P = _names(BASE_PERSONS, persons, "person")
    requester = P[0]
    holders = ("none", "mbot") + P
    robot_v = Variable("robot", R, VarType.ENUM)
    have_v = Variable("have", holders, VarType.ENUM)
    asked_v = Variable("asked", ("none",) + P, VarType.ENUM)
    at_v = [Variable(Compound("at", (p,)), R, VarType.ENUM) for p in P]
    coke_v = Variable("coke", R, VarType.ENUM)
    state_vars = (robot_v, have_v, asked_v, *at_v, coke_v)
    ROBOT, HAVE, ASKED = (Ref(Layer.CUR, i) for i in range(3))
    AT = [Ref(Layer.CUR, 3 + i) for i in range(len(P))]
    COKE = Ref(Layer.CUR, 3 + len(P))
    N_ROBOT, N_HAVE = Ref(Layer.NEXT, 0), Ref(Layer.NEXT, 1)
    N_AT = [Ref(Layer.NEXT, 3 + i) for i in range(len(P))]

    def same(a, b):
        return Cmp("==", a, b)

    labels, actions, rewards = [], [], []

    def action(label, pre, cost):
        labels.append(label)
        actions.append((label, pre))
        rewards.append((label, cost))

    for r in R:
        action(Compound("navigate", (r,)), TRUE, -7.0)
    action("wait", TRUE, -5.0)
    action(Compound("grasp", ("coke",)), eq(HAVE, "none"), -25.0)
    for i, p in enumerate(P):
        action(Compound("deliver", ("coke", p)), conj(eq(HAVE, "mbot"), same(AT[i], ROBOT)), -6.0)
        action(Compound("receive", ("coke", p)), conj(eq(HAVE, p), same(AT[i], ROBOT)), -6.0)
        action(Compound("ask_help", ("coke", p)),
               conj(eq(HAVE, "none"), eq(ASKED, "none"), same(AT[i], ROBOT)), -20.0 if p == requester else -6.0)
    action_v = Variable("action", tuple(labels), VarType.ENUM)
    is_act = lambda label: eq(ACT, label)  # noqa: E731
    c = Const

    robot_rules = tuple(
        Rule(is_act(Compound("navigate", (r,))), Categorical((Outcome(c(0.85), c(r)), Outcome(c(0.15), ROBOT))))
        for r in R
    )
    have_rules = [
        Rule(conj(is_act(Compound("grasp", ("coke",))), same(COKE, ROBOT)),
             Categorical((Outcome(c(0.7), c("mbot")), Outcome(c(0.3), c("none"))))),
    ]
    asked_rules = []
    at_rules = [[] for _ in P]
    for i, p in enumerate(P):
        have_rules.append(Rule(is_act(Compound("deliver", ("coke", p))),
                               Categorical((Outcome(c(0.9), c(p)), Outcome(c(0.05), c("mbot")), Outcome(c(0.05), c("none"))))))
        have_rules.append(Rule(is_act(Compound("receive", ("coke", p))),
                               Categorical((Outcome(c(0.9), c("mbot")), Outcome(c(0.05), c(p)), Outcome(c(0.05), c("none"))))))
        have_rules.append(Rule(conj(eq(ASKED, p), eq(HAVE, "none"), same(AT[i], COKE)),
                               Categorical((Outcome(c(0.9), c(p)), Outcome(c(0.1), c("none"))))))
        asked_rules.append(Rule(is_act(Compound("ask_help", ("coke", p))), Categorical((Outcome(c(1.0), c(p)),))))
        asked_rules.append(Rule(conj(eq(ASKED, p), eq(N_HAVE, "mbot")), Categorical((Outcome(c(1.0), c("none")),))))
        at_rules[i].append(Rule(conj(eq(ASKED, p), eq(HAVE, "none"), Cmp("!=", AT[i], COKE)),
                                Categorical((Outcome(c(0.8), COKE), Outcome(c(0.2), AT[i])))))
        at_rules[i].append(Rule(conj(eq(ASKED, p), eq(HAVE, p), Cmp("!=", AT[i], ROBOT)),
                                Categorical((Outcome(c(0.8), ROBOT), Outcome(c(0.2), AT[i])))))
        if wander > 0:
            for k, r in enumerate(R):
                at_rules[i].append(Rule(conj(Cmp("!=", ASKED, c(p)), eq(AT[i], r)),
                                        Categorical((Outcome(c(1 - wander), c(r)), Outcome(c(wander), c(R[(k + 1) % len(R)]))))))
    coke_rules = [Rule(eq(N_HAVE, "mbot"), Categorical((Outcome(c(1.0), N_ROBOT),)))]
    for i, p in enumerate(P):
        coke_rules.append(Rule(eq(N_HAVE, p), Categorical((Outcome(c(1.0), N_AT[i]),))))
    persist = Default(DefaultKind.PERSIST, generated=True)
    next_cpds = (
        CPD(robot_rules, persist),
        CPD(tuple(have_rules), persist),
        CPD(tuple(asked_rules), persist),
        *(CPD(tuple(rs), persist) for rs in at_rules),
        CPD(tuple(coke_rules), persist),
    )
    reward = Reward(RewardMode.FIRST_MATCH, tuple(RewardTerm(is_act(lbl), c(cost)) for lbl, cost in rewards))
    default_places = {"robert": "bed", "lynda": "kitchen_table", "melanie": "sofa"}
    places = dict(places or {})
    init_at = [places.get(p, default_places.get(p, R[k % len(R)])) for k, p in enumerate(P)]
    coke_at = robot if have == "mbot" else (init_at[P.index(have)] if have in P else coke)
    initial = (InitialState(1.0, (robot, have, asked, *init_at, coke_at)),)
    return Model(
        name=f"coke-mission-{persons}x{regions}" + (f"-wander{wander}" if wander else ""),
        language="ir",
        state_vars=state_vars,
        action_vars=(action_v,),
        actions=tuple(Action(lbl, (k,), pre) for k, (lbl, pre) in enumerate(actions)),
        next_cpds=next_cpds,
        reward=reward,
        initial=initial,
        discount=discount,
        horizon=horizon,
        terminal=conj(eq(HAVE, requester), eq(ASKED, "none")),
        terminal_reward=Reward(RewardMode.FIRST_MATCH, (RewardTerm(TRUE, c(100.0)),)),
        max_value=100.0,
    )


# The paper's situations, as initial states of the IR mission (name -> kwargs).
MISSION_STATES = {
    "coke-on-bed step 1": dict(robot="bed", coke="bed"),
    "coke-on-bed step 2": dict(robot="bed", have="mbot"),
    "kitchen step 1": dict(robot="bed", coke="kitchen_table"),
    "kitchen step 2": dict(robot="kitchen_table", coke="kitchen_table"),
    "kitchen step 4": dict(robot="bed", asked="lynda", have="lynda", places={"lynda": "bed"}),
}


# --- the domain's own facts ------------------------------------------------------------


def test_mission_validates_and_enumerates():
    from symbio.backends import Problem
    from symbio.compiler import validate_model as validate

    m = mission_model()
    validate(m)
    flat = Problem(m).flat
    assert 50 < flat.n_states < 5000
    big = mission_model(persons=10, regions=10, wander=0.1)
    validate(big)


def test_value_iteration_picks_the_papers_actions_where_they_are_clear():
    from symbio.backends import Problem, SolveSettings, get_backend

    vi = get_backend("vi")
    assert vi.solve(Problem(mission_model(**MISSION_STATES["coke-on-bed step 1"])), SolveSettings()).action == "grasp(coke)"
    assert vi.solve(Problem(mission_model(**MISSION_STATES["coke-on-bed step 2"])), SolveSettings()).action \
        == "deliver(coke,robert)"
    assert vi.solve(Problem(mission_model(**MISSION_STATES["kitchen step 4"])), SolveSettings()).action \
        == "receive(coke,lynda)"
