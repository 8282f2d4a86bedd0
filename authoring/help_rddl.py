"""The help library in RDDL: a generator, since RDDL has no includes.

A help-type domain is written once, as the DDC declarations that
``domains/ddc/help/help.pl`` reads (persons, tasks, capabilities, costs; see
that file's header). :func:`read_declarations` reads them from the DDC file
with symbio's own Prolog, :func:`render_domain` writes the same model as an
RDDL domain with its non-fluents, and :func:`render_instance` an instance for
one start state, taken from the DDC domain compiled with that scenario's
observations (or its priors): both languages start from the same state and,
under value iteration, give every action the same Q value
(``tests/test_help_types.py``).

    python -m symbio.authoring.help_rddl domains/ddc/help_coke.pl \\
        domains/ddc/scenarios/help_coke_unknown.txt --out domains/rddl

writes ``help_coke.rddl`` and ``scenarios/help_coke_unknown.rddl``. The RDDL
names: DDC terms become enum values (``grasp(coke)`` is ``@grasp_coke``),
``do(T)`` is ``do(@T)``, ``ask_replace(P,T)`` ``ask-replace(@P, @T)``,
``ask_info(P,Q)`` ``ask-info(@P, @Q)``, ``ask_demo(P,K)`` ``ask-demo(@P, @K)``
(:attr:`Declarations.ddc_labels` maps one to the other). DDC's stop pays the
goal once and ends the episode; RDDL has no terminal states, so ``paid``
pays it once and zeroes every reward after it, which gives the same values.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass, field

from ..errors import ModelError, SymbioError, UsageError
from ..files import write_atomic

HELP_TYPES = ("replacement", "information", "demonstration")
LEVELS = ("novice", "taught")


@dataclass(frozen=True)
class Declarations:
    """What a help-type domain declares (the facts help.pl reads), as text and numbers."""

    name: str
    robot: str
    persons: tuple[str, ...]
    tasks: tuple[str, ...]                         # in mission order
    task_cost: dict[str, float]
    goal: float
    robot_cap: dict[str, object]                   # task -> p, or ("skill"|"needs", K|Q, {level: p})
    person_cap: dict[tuple[str, str], float]
    skills: tuple[str, ...]
    uses: dict[str, str]
    uncertain: dict[str, tuple[tuple[float, str], ...]]
    replaceable: frozenset[str]
    offers: frozenset[str]
    cost_person: dict[str, float]
    complexity: dict[str, float]
    per_request: float
    max_requests: int
    moods: dict[str, tuple[tuple[float, str], ...]]
    refusal: dict[str, float]
    never_helps: frozenset[str]
    source: str = field(default="", compare=False)

    @property
    def ddc_labels(self) -> dict[str, str]:
        """Every RDDL action label (spaces removed) -> the DDC label of the same action."""
        out = {f"do(@{ident(t)})": f"do({t})" for t in self.tasks}
        for p in self.persons:
            if "replacement" in self.offers:
                out.update({f"ask-replace(@{ident(p)},@{ident(t)})": f"ask_replace({p},{t})" for t in self.tasks})
            if "information" in self.offers:
                out.update({f"ask-info(@{ident(p)},@{ident(q)})": f"ask_info({p},{q})" for q in self.uncertain})
            if "demonstration" in self.offers:
                out.update({f"ask-demo(@{ident(p)},@{ident(k)})": f"ask_demo({p},{k})" for k in self.skills})
        return out


def ident(text: str) -> str:
    """An RDDL identifier for a DDC term's text: ``deliver(coke,robert)`` -> ``deliver_coke_robert``."""
    out = re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")
    return out if out and out[0].isalpha() else "x_" + out


def read_declarations(path: str) -> Declarations:
    """The declarations of the DDC help-type domain at ``path`` (it and its includes)."""
    from ..compiler.ddc.program import StaticClause, load_program
    from ..compiler.ddc.prolog.engine import Engine, index_clauses
    from ..compiler.ddc.prolog.reader import read_term
    from ..compiler.ddc.prolog.terms import Number, to_text

    program = load_program(path)
    static = [(c.head, c.body) for c in program.clauses if isinstance(c, StaticClause)]
    engine = Engine(index_clauses(static), dynamic=set())

    def ask(goal: str) -> list[tuple]:
        term = read_term(goal, "<help_rddl>")
        out = []
        for answer in engine.answers(term):
            out.append(tuple(answer.args) if hasattr(answer, "args") else ())
        return out

    def num(t, what: str) -> float:
        if not isinstance(t, Number):
            raise ModelError(f"{path}: {what} is {to_text(t)}, not a number")
        return float(t.value)

    def txt(t) -> str:
        return to_text(t)

    def listed(t, what: str) -> tuple[tuple[float, str], ...]:
        from ..compiler.ddc.prolog.terms import proper_list

        items = proper_list(t)
        if items is None:
            raise ModelError(f"{path}: {what} is not a list of P:Value")
        out = []
        for item in items:
            if not (hasattr(item, "functor") and item.functor == ":" and len(item.args) == 2):
                raise ModelError(f"{path}: {what}: {to_text(item)} is not P:Value")
            out.append((num(item.args[0], what), txt(item.args[1])))
        return tuple(out)

    def one(goal: str, what: str):
        found = ask(goal)
        if len(found) != 1:
            raise ModelError(f"{path}: declare exactly one {what} ({len(found)} found)")
        return found[0]

    robot = txt(one("robot(R)", "robot(R)")[0])
    persons = tuple(txt(a[0]) for a in ask("person(P)"))
    staged = sorted((int(num(a[0], "a task's index")), txt(a[1])) for a in ask("task(I, T)"))
    if [i for i, _ in staged] != list(range(len(staged))) or not staged:
        raise ModelError(f"{path}: task(I, T) must number the tasks 0, 1, 2, ... (found {[i for i, _ in staged]})")
    tasks = tuple(t for _, t in staged)
    uses = {txt(a[0]): txt(a[1]) for a in ask("uses(T, K)")}
    needs = {txt(a[0]): txt(a[1]) for a in ask("needs(T, Q)")}
    uncertain = {txt(a[0]): listed(a[1], f"uncertain({txt(a[0])}, D)") for a in ask("uncertain(Q, D)")}
    caps3 = {(txt(a[0]), txt(a[1])): num(a[2], "a capability") for a in ask("capability(A, T, C)")}
    caps4 = {(txt(a[0]), txt(a[1]), txt(a[2])): num(a[3], "a capability") for a in ask("capability(A, T, L, C)")}
    robot_cap: dict[str, object] = {}
    for t in tasks:   # help.pl's order: a skill, else a needed fact, else a plain capability
        if t in uses:
            table = {lv: caps4.get((robot, t, lv)) for lv in LEVELS}
            kind, key = "skill", uses[t]
        elif t in needs:
            if needs[t] not in uncertain:
                raise ModelError(f"{path}: {t} needs {needs[t]}, which is not declared uncertain(Q, D)")
            table = {lv: caps4.get((robot, t, lv)) for lv in ("unknown",) + tuple(v for _, v in uncertain[needs[t]])}
            kind, key = "needs", needs[t]
        else:
            if (robot, t) not in caps3:
                raise ModelError(f"{path}: declare capability({robot}, {t}, C)")
            robot_cap[t] = caps3[(robot, t)]
            continue
        missing = [lv for lv, p in table.items() if p is None]
        if missing:
            raise ModelError(f"{path}: declare capability({robot}, {t}, L, C) for L = {', '.join(missing)}")
        robot_cap[t] = (kind, key, table)
    person_cap = {(a, t): p for (a, t), p in caps3.items() if a in persons}
    costs = {}
    for a in ask("cost(F, C)"):
        costs[txt(a[0])] = num(a[1], f"cost({txt(a[0])}, C)")
    max_req = ask("max_requests(M)")
    offers = frozenset(txt(a[0]) for a in ask("offers(T)"))
    bad = offers - set(HELP_TYPES)
    if bad:
        raise ModelError(f"{path}: offers({sorted(bad)[0]}): the help types are {', '.join(HELP_TYPES)}")
    if not max_req:
        raise ModelError(f"{path}: declare max_requests(M) (the request counter's limit)")
    goal = one("goal_reward(G)", "goal_reward(G)")[0]
    return Declarations(
        name=os.path.splitext(os.path.basename(path))[0],
        robot=robot,
        persons=persons,
        tasks=tasks,
        task_cost={txt(a[0]): num(a[1], "a task cost") for a in ask("task_cost(T, C)")},
        goal=num(goal, "goal_reward"),
        robot_cap=robot_cap,
        person_cap=person_cap,
        skills=tuple(txt(a[0]) for a in ask("skill(K)")),
        uses=uses,
        uncertain=uncertain,
        replaceable=frozenset(txt(a[0]) for a in ask("replaceable(T)")),
        offers=offers,
        cost_person={p: costs.get(f"person({p})", 0.0) for p in persons},
        complexity={h: costs.get(f"complexity({h})", 0.0) for h in HELP_TYPES},
        per_request=costs.get("per_request", 0.0),
        max_requests=int(num(max_req[0][0], "max_requests")),
        moods={txt(a[0]): listed(a[1], f"mood_prior({txt(a[0])}, D)") for a in ask("mood_prior(P, D)")},
        refusal={txt(a[0]): num(a[1], "a refusal probability") for a in ask("refusal(M, R)")},
        never_helps=frozenset(txt(a[0]) for a in ask("never_helps(P)")),
        source=path,
    )


def _n(x: float) -> str:
    return repr(float(x))


def _enum(values) -> str:
    return "{ " + ", ".join(f"@{ident(v)}" for v in values) + " }"


def _chain(cases: list[tuple[str, str]], otherwise: str, indent: str) -> str:
    """``if (c1) then v1 else if ... else otherwise`` over several lines."""
    out = ""
    for i, (cond, value) in enumerate(cases):
        out += ("" if i == 0 else f"\n{indent}else ") + f"if ({cond}) then {value}"
    return (out + f"\n{indent}else {otherwise}") if cases else otherwise


def render_domain(d: Declarations, header: str | None = None) -> str:
    """The RDDL domain (and its non-fluents) of the declarations ``d``; ``header`` replaces the opening comment."""
    n = len(d.tasks)
    stages = [f"s{i}" for i in range(n + 1)]
    last = f"@s{n}"
    counts = [f"n{i}" for i in range(d.max_requests + 1)]
    values = ["unknown"] + sorted({v for dist in d.uncertain.values() for _, v in dist})
    moods = sorted({m for dist in d.moods.values() for _, m in dist} | set(d.refusal)) or ["calm"]
    rep, info, demo = ("replacement" in d.offers, "information" in d.offers and d.uncertain,
                       "demonstration" in d.offers and d.skills)
    L: list[str] = []
    w = L.append
    w("////////////////////////////////////////////////////////////////////////////////")
    if header is None:
        w(f"// {d.name}: generated by symbio.authoring.help_rddl from {os.path.basename(d.source)}")
        w("// (the help library's model, domains/ddc/help/help.pl, in RDDL). Do not edit:")
        w("// edit the DDC declarations and generate it again.")
    else:
        L.extend(header.rstrip("\n").split("\n"))
    w("// Needs pyRDDLGym's parser (enum values, nested fluents): pip install 'symbio[rddl-full]'.")
    w("////////////////////////////////////////////////////////////////////////////////")
    w("")
    w(f"domain {ident(d.name)}_mdp {{")
    w("    requirements = { reward-deterministic, preconditions };")
    w("")
    w("    types {")
    w(f"        person   : {_enum(d.persons)};")
    w(f"        task     : {_enum(d.tasks)};")
    w(f"        stage    : {_enum(stages)};   // the index of the current task; {last}: all done")
    w(f"        count    : {_enum(counts)};   // requests a person had")
    w(f"        mood     : {_enum(moods)};")
    if d.skills:
        w(f"        ability  : {_enum(d.skills)};")
        w(f"        proficiency : {_enum(LEVELS)};")
    if d.uncertain:
        w(f"        question : {_enum(d.uncertain)};")
        w(f"        answer   : {_enum(values)};   // what the robot knows of a question")
    w("    };")
    w("")
    w("    pvariables {")
    w(f"        GOAL-REWARD : {{ non-fluent, real, default = {_n(d.goal)} }};")
    w("        TASK-COST(task) : { non-fluent, real, default = 0.0 };")
    w("        ROBOT-CAP(task) : { non-fluent, real, default = 0.0 };        // a plain task")
    if d.skills:
        w("        ROBOT-CAP-SKILL(task, proficiency) : { non-fluent, real, default = 0.0 };")
    if d.uncertain:
        w("        ROBOT-CAP-KNOWN(task, answer) : { non-fluent, real, default = 0.0 };")
        w("        PRIOR(question, answer) : { non-fluent, real, default = 0.0 };   // the robot's belief")
    w("        CAP(person, task) : { non-fluent, real, default = 0.0 };       // a person does it")
    w("        PERSON-COST(person) : { non-fluent, real, default = 0.0 };")
    w(f"        PER-REQUEST : {{ non-fluent, real, default = {_n(d.per_request)} }};")
    for h in HELP_TYPES:
        w(f"        COMPLEXITY-{h.upper()} : {{ non-fluent, real, default = {_n(d.complexity[h])} }};")
    w("        COUNT-VALUE(count) : { non-fluent, real, default = 0.0 };")
    w("        HAS-MOOD(person) : { non-fluent, bool, default = false };")
    w("        MOOD-PROB(person, mood) : { non-fluent, real, default = 0.0 };")
    w("        REFUSAL(mood) : { non-fluent, real, default = 0.0 };")
    w("        NEVER-HELPS(person) : { non-fluent, bool, default = false };")
    w("")
    w("        stage : { state-fluent, stage, default = @s0 };")
    w("        requests(person) : { state-fluent, count, default = @n0 };")
    if d.skills:
        w("        skill(ability) : { state-fluent, proficiency, default = @novice };")
    if d.uncertain:
        w("        known(question) : { state-fluent, answer, default = @unknown };")
    w("        paid : { state-fluent, bool, default = false };")
    w("")
    w("        asking(person) : { interm-fluent, bool, level = 1 };")
    w("        mood(person) : { interm-fluent, mood, level = 2 };")
    w("        agree(person) : { interm-fluent, bool, level = 3 };")
    w("        success : { interm-fluent, bool, level = 4 };     // the current task succeeded")
    w("")
    w("        do(task) : { action-fluent, bool, default = false };")
    if rep:
        w("        ask-replace(person, task) : { action-fluent, bool, default = false };")
    if info:
        w("        ask-info(person, question) : { action-fluent, bool, default = false };")
    if demo:
        w("        ask-demo(person, ability) : { action-fluent, bool, default = false };")
    w("    };")
    w("")
    asks = []
    if rep:
        asks.append("(exists_{?t : task} [ ask-replace(?p, ?t) ])")
    if info:
        asks.append("(exists_{?q : question} [ ask-info(?p, ?q) ])")
    if demo:
        asks.append("(exists_{?k : ability} [ ask-demo(?p, ?k) ])")
    w("    cpfs {")
    w(f"        asking(?p) = {' | '.join(asks) if asks else 'false'};")
    mood_dist = ", ".join(f"@{ident(m)} : MOOD-PROB(?p, @{ident(m)})" for m in moods)
    w(f"        // a latent mood, drawn at each request")
    w(f"        mood(?p) = if (asking(?p) ^ HAS-MOOD(?p)) then Discrete(mood, {mood_dist}) else @{ident(moods[0])};")
    w("        agree(?p) = if (~asking(?p) | NEVER-HELPS(?p)) then false")
    w("                    else if (HAS-MOOD(?p)) then Bernoulli(1 - REFUSAL(mood(?p)))")
    w("                    else true;")
    cases = []
    for t in d.tasks:
        cap = d.robot_cap[t]
        if isinstance(cap, tuple):
            kind, key, _ = cap
            p = (f"ROBOT-CAP-SKILL(@{ident(t)}, skill(@{ident(key)}))" if kind == "skill"
                 else f"ROBOT-CAP-KNOWN(@{ident(t)}, known(@{ident(key)}))")
        else:
            p = f"ROBOT-CAP(@{ident(t)})"
        cases.append((f"do(@{ident(t)})", f"Bernoulli({p})"))
    if rep:
        cases.append(("(exists_{?p : person, ?t : task} [ ask-replace(?p, ?t) ^ agree(?p) ])",
                      "Bernoulli((sum_{?p : person, ?t : task} [ ask-replace(?p, ?t) * CAP(?p, ?t) ]))"))
    w("        success = " + _chain(cases, "false", "                  ") + ";")
    w("")
    nxt = [(f"stage == @s{i}", f"@s{i + 1}") for i in range(n)]
    w("        stage' = if (success) then (" + _chain(nxt, "stage", "                      ") + ")")
    w("                 else stage;")
    inc = [(f"requests(?p) == @n{i}", f"@n{i + 1}") for i in range(d.max_requests)]
    w("        requests'(?p) = if (asking(?p)) then (" + _chain(inc, "requests(?p)", "                       ") + ")")
    w("                        else requests(?p);")
    if d.skills:
        teach = "exists_{?p : person} [ ask-demo(?p, ?k) ^ agree(?p) ]" if demo else "false"
        w(f"        skill'(?k) = if ({teach}) then @taught else skill(?k);")
    if d.uncertain:
        told = "exists_{?p : person} [ ask-info(?p, ?q) ^ agree(?p) ]" if info else "false"
        dist = ", ".join(f"@{ident(v)} : PRIOR(?q, @{ident(v)})" for v in values)
        w(f"        // the answer is drawn from the robot's belief")
        w(f"        known'(?q) = if ({told}) then Discrete(answer, {dist}) else known(?q);")
    w(f"        paid' = paid | (stage == {last});  // check: intended action-independent: it records that the"
      " goal stage was reached; the actions reach it through stage")
    w("    };")
    w("")
    terms = ["(sum_{?p : person} [ asking(?p) * (PERSON-COST(?p) + PER-REQUEST * COUNT-VALUE(requests(?p))) ])"]
    if rep:
        terms.append("COMPLEXITY-REPLACEMENT * (sum_{?p : person, ?t : task} [ ask-replace(?p, ?t) ])")
    if info:
        terms.append("COMPLEXITY-INFORMATION * (sum_{?p : person, ?q : question} [ ask-info(?p, ?q) ])")
    if demo:
        terms.append("COMPLEXITY-DEMONSTRATION * (sum_{?p : person, ?k : ability} [ ask-demo(?p, ?k) ])")
    terms.append("(sum_{?t : task} [ do(?t) * TASK-COST(?t) ])")
    w("    // the cost factors of a request add up: who, how often already, which help type")
    w("    reward =")
    w(f"        if (~paid ^ (stage == {last})) then GOAL-REWARD")
    w(f"        else if (stage == {last}) then 0")
    w("        else - " + "\n             - ".join(terms) + ";")
    w("")
    acts = ["(sum_{?t : task} [ do(?t) ])"]
    if rep:
        acts.append("(sum_{?p : person, ?t : task} [ ask-replace(?p, ?t) ])")
    if info:
        acts.append("(sum_{?p : person, ?q : question} [ ask-info(?p, ?q) ])")
    if demo:
        acts.append("(sum_{?p : person, ?k : ability} [ ask-demo(?p, ?k) ])")
    total = " + ".join(acts)
    w("    action-preconditions {")
    w(f"        ({total}) <= 1;")
    w(f"        (stage ~= {last}) => (({total}) == 1);   // one action a step until the mission is done")
    for i, t in enumerate(d.tasks):
        w(f"        do(@{ident(t)}) => (stage == @s{i});")
    if rep:
        for i, t in enumerate(d.tasks):
            if t in d.replaceable:
                w(f"        forall_{{?p : person}} [ ask-replace(?p, @{ident(t)}) => (stage == @s{i}) ];")
            else:
                w(f"        forall_{{?p : person}} [ ~ask-replace(?p, @{ident(t)}) ];")
    if info:
        w("        forall_{?p : person, ?q : question} [ ask-info(?p, ?q) => (known(?q) == @unknown) ];")
    if demo:
        for k in d.skills:
            at = [f"(stage == @s{i})" for i, t in enumerate(d.tasks) if d.uses.get(t) == k]
            where = " | ".join(at) if at else "false"
            w(f"        forall_{{?p : person}} [ ask-demo(?p, @{ident(k)}) => ((skill(@{ident(k)}) == @novice) ^ ({where})) ];")
    w("    };")
    w("}")
    w("")
    w(f"non-fluents nf_{ident(d.name)} {{")
    w(f"    domain = {ident(d.name)}_mdp;")
    w("    non-fluents {")
    for t in d.tasks:
        if d.task_cost.get(t):
            w(f"        TASK-COST(@{ident(t)}) = {_n(d.task_cost[t])};")
    for t in d.tasks:
        cap = d.robot_cap[t]
        if isinstance(cap, tuple):
            kind, _, table = cap
            fl = "ROBOT-CAP-SKILL" if kind == "skill" else "ROBOT-CAP-KNOWN"
            for lv, p in table.items():
                w(f"        {fl}(@{ident(t)}, @{ident(lv)}) = {_n(p)};")
        else:
            w(f"        ROBOT-CAP(@{ident(t)}) = {_n(cap)};")
    for q, dist in d.uncertain.items():
        probs: dict[str, float] = {}
        total_p = sum(p for p, _ in dist)
        for p, v in dist:
            probs[v] = probs.get(v, 0.0) + p / total_p
        for v, p in probs.items():
            w(f"        PRIOR(@{ident(q)}, @{ident(v)}) = {_n(p)};")
    for (p, t), c in d.person_cap.items():
        if t in d.tasks:
            w(f"        CAP(@{ident(p)}, @{ident(t)}) = {_n(c)};")
    for p in d.persons:
        if d.cost_person[p]:
            w(f"        PERSON-COST(@{ident(p)}) = {_n(d.cost_person[p])};")
    for i in range(1, d.max_requests + 1):
        w(f"        COUNT-VALUE(@n{i}) = {_n(i)};")
    for p, dist in d.moods.items():
        if p not in d.persons:
            continue
        w(f"        HAS-MOOD(@{ident(p)}) = true;")
        total_p = sum(x for x, _ in dist)
        probs = {}
        for x, m in dist:
            probs[m] = probs.get(m, 0.0) + x / total_p
        for m, x in probs.items():
            w(f"        MOOD-PROB(@{ident(p)}, @{ident(m)}) = {_n(x)};")
    for m, r in d.refusal.items():
        w(f"        REFUSAL(@{ident(m)}) = {_n(r)};")
    for p in sorted(d.never_helps):
        w(f"        NEVER-HELPS(@{ident(p)}) = true;")
    w("    };")
    w("}")
    return "\n".join(L) + "\n"


def start_state(ddc_path: str, observations: str | None) -> dict[str, str]:
    """The DDC domain's start state (its priors, or the scenario's observations) as ``name: value`` text."""
    from ..compiler import DdcOptions, compile_file
    from ..compiler.ir.model import UNDEF
    from ..compiler.ir.values import format_value

    model = compile_file(ddc_path, None, DdcOptions(observations=observations)).model
    if len(model.initial) != 1:
        raise ModelError(f"{observations or ddc_path}: the start state is not one state ({len(model.initial)} found)")
    out = {}
    for var, value in zip(model.state_vars, model.initial[0].values):
        if value is UNDEF:
            raise ModelError(f"{observations or ddc_path}: the start state gives {format_value(var.name)} no value")
        out[format_value(var.name)] = format_value(value)
    return out


def render_instance(d: Declarations, name: str, state: dict[str, str], comment: str = "",
                    horizon: int = 10, discount: float = 0.9, generated: bool = True) -> str:
    """An RDDL instance of ``d``'s domain that starts in ``state`` (from :func:`start_state`)."""
    init = []
    for key, value in state.items():
        m = re.fullmatch(r"(stage|requests|skill|known)(?:\((.*)\))?", key)
        if not m:
            continue
        fluent, arg = m.group(1), m.group(2)
        if fluent == "stage":
            rhs, default = f"@s{int(value)}", "@s0"
        elif fluent == "requests":
            rhs, default = f"@n{min(int(value), d.max_requests)}", "@n0"
        else:
            rhs, default = f"@{ident(value)}", "@novice" if fluent == "skill" else "@unknown"
        if rhs != default:
            init.append(f"        {fluent}{'' if arg is None else f'(@{ident(arg)})'} = {rhs};")
    lines = [f"// {comment}" if comment else f"// a start state of {d.name}"]
    if generated:
        lines.append(f"// (generated by symbio.authoring.help_rddl from {os.path.basename(d.source)})")
    lines += [f"instance {ident(name)} {{",
             f"    domain = {ident(d.name)}_mdp;",
             f"    non-fluents = nf_{ident(d.name)};"]
    if init:
        lines += ["    init-state {"] + init + ["    };"]
    lines += ["    max-nondef-actions = 1;", f"    horizon = {horizon};", f"    discount = {discount};", "}"]
    return "\n".join(lines) + "\n"


def scenario_comment(path: str) -> str:
    """The first comment line of a scenario file, without its marker."""
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            s = line.strip()
            if s.startswith(("#", "%")):
                return s.lstrip("#% ").strip()
    return ""


def generate(ddc_path: str, scenarios: list[str], out_dir: str) -> list[str]:
    """Write ``out_dir/NAME.rddl`` and ``out_dir/scenarios/SCENARIO.rddl`` for each scenario; the paths."""
    d = read_declarations(ddc_path)
    written = []
    os.makedirs(out_dir, exist_ok=True)
    target = os.path.join(out_dir, d.name + ".rddl")
    write_atomic(target, render_domain(d))
    written.append(target)
    for sc in scenarios:
        stem = os.path.splitext(os.path.basename(sc))[0]
        os.makedirs(os.path.join(out_dir, "scenarios"), exist_ok=True)
        path = os.path.join(out_dir, "scenarios", stem + ".rddl")
        write_atomic(path, render_instance(d, stem, start_state(ddc_path, sc), scenario_comment(sc)))
        written.append(path)
    if not scenarios:   # the priors' start
        path = os.path.join(out_dir, d.name + "_start.rddl")
        write_atomic(path, render_instance(d, d.name + "_start", start_state(ddc_path, None)))
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m symbio.authoring.help_rddl DOMAIN.pl [SCENARIO ...] --out DIR``."""
    args = list(sys.argv[1:] if argv is None else argv)
    out = "."
    if "--out" in args:
        i = args.index("--out")
        if i + 1 >= len(args):
            print("usage error: --out needs a directory", file=sys.stderr)
            return UsageError.exit_code
        out = args[i + 1]
        del args[i:i + 2]
    if not args or any(a.startswith("-") for a in args):
        print("usage: python -m symbio.authoring.help_rddl DOMAIN.pl [SCENARIO ...] --out DIR", file=sys.stderr)
        return UsageError.exit_code
    try:
        for path in generate(args[0], args[1:], out):
            print(f"wrote {path}")
    except SymbioError as err:
        print(str(err), file=sys.stderr)
        return err.exit_code
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
