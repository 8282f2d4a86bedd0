"""``symbio explain``: which rule decided every variable's next value and the reward, and why the others did not.

One (state, action) pair is evaluated as a step is (every branch of the
per-step and next-state variables, in evaluation order); for each variable
it lists the rules that decided it (with the probability that each did,
over the branches of what was decided before it), its resulting
distribution, and for every other rule whose condition could hold under
this action the first part of the condition that failed (or the earlier
rule that decided first). Then the same for the reward. Without an action,
it lists each action's admissibility in the state and, for the others, the
failing part of its precondition.

A state is written ``var=value`` pairs separated by commas, in the domain's
own syntax (``located(mbot)=kitchen_table, asked=(none,none)``), or given
as a file of such pairs, one per line (``var = value`` or ``var: value``);
variables it does not name keep their value in the start state.
"""

from __future__ import annotations

import os

import numpy as np

from ...errors import UsageError
from ...files import read_input
from ..ir.model import RewardMode, Model
from ..mdp.evaluate import Batch, Compiler, Tables
from .coverage import Coverage, Stepper
from .describe import dist_text, expr_text, failing_part
from .findings import name
from .reach import initial_rows


def _norm(text: str) -> str:
    return "".join(text.split())


def _split_top(text: str) -> list[str]:
    """``text`` split at commas outside brackets and quotes."""
    parts, depth, cur, quote = [], 0, [], None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch in ",\n" and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts if p.strip() and not p.strip().startswith(("%", "#", "//"))]


def parse_state(model: Model, text: str | None) -> np.ndarray:
    """The state a user typed (or a file of it), over the start state; a usage error names what is wrong."""
    row = initial_rows(model)[0].copy()
    if not text:
        return row
    if os.path.isfile(text):
        try:
            text = read_input(text).decode("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise UsageError(f"cannot read the state file {text}: {exc}") from None
        items = []
        for line in text.splitlines():
            line = line.strip()
            if line and not line.startswith(("%", "#", "//")):
                items.append(line if "=" in line else line.replace(": ", "=", 1))
    else:
        items = _split_top(text)
    by_name = {_norm(name(model, v.name)): j for j, v in enumerate(model.state_vars)}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"--state: {item!r} is not var=value")
        j = by_name.get(_norm(key))
        if j is None:
            known = ", ".join(sorted(name(model, v.name) for v in model.state_vars)[:12])
            raise UsageError(f"--state: {key.strip()} is not a state variable (they are: {known}, ...)")
        var = model.state_vars[j]
        values = {_norm(name(model, x)): i for i, x in enumerate(var.domain)}
        if _norm(value) in ("undefined", "undef"):
            row[j] = len(var.domain)
            continue
        i = values.get(_norm(value))
        if i is None:
            shown = ", ".join(name(model, x) for x in var.domain[:12])
            raise UsageError(f"--state: {value.strip()} is not a value of {key.strip()} (its values: {shown})")
        row[j] = i
    return row


def parse_action(model: Model, text: str) -> int:
    want = _norm(text)
    for a in range(len(model.actions)):
        if _norm(model.action_label(a)) == want:
            return a
    shown = ", ".join(model.action_label(a) for a in range(min(len(model.actions), 12)))
    raise UsageError(f"--action: {text} is not an action of the model (they are: {shown}, ...)")


def explain(model: Model, state: np.ndarray, action: int | None) -> dict:
    """What decided each variable and the reward in ``state`` under ``action`` (None: admissibility)."""
    stepper = Stepper(model, Coverage(), np.random.default_rng(0))
    compiler = Compiler(Tables(model))
    from ..mdp.flatten import describe_values

    rows = np.array([state], dtype=np.int64)
    out = {"state": describe_values(model, state), "terminal": bool(stepper.terminal(rows)[0])}
    app = stepper.applicable(rows)[0]
    if action is None:
        out["actions"] = [_admissible(model, compiler, rows, a, bool(app[a])) for a in range(len(model.actions))]
        return out
    out["action"] = model.action_label(action)
    out["admissible"] = bool(app[action])
    if not app[action]:
        out["why_not_admissible"] = _admissible(model, compiler, rows, action, False).get("failed")
    out["variables"], out["reward"] = _step(model, stepper, compiler, rows, action)
    return out


def _admissible(model, compiler, rows, a, ok) -> dict:
    entry = {"action": model.action_label(a), "admissible": ok, "source": _loc(model.actions[a].source)}
    if not ok:
        batch = Batch(rows, np.array([model.actions[a].assignment], dtype=np.int64).reshape(1, -1))
        part = failing_part(compiler, model.actions[a].precondition, batch)
        entry["failed"] = None if part is None else expr_text(model, part)
    return entry


def _loc(loc) -> str | None:
    return None if loc is None else str(loc)


def _step(model: Model, stepper: Stepper, compiler: Compiler, rows: np.ndarray, a: int):
    _pre, layers, reward = stepper.prepared(a)
    Vs, Vi = len(model.state_vars), len(model.interm_vars)
    action_row = np.array([model.actions[a].assignment], dtype=np.int64).reshape(1, -1)
    batch = Batch(rows, action_row, np.zeros((1, Vi), np.int64), np.zeros((1, Vs), np.int64))
    base, prob = np.zeros(1, np.int64), np.ones(1)
    variables = []
    for layer, per_var, tables in layers:
        cpds = model.interm_cpds if layer == "interm" else model.next_cpds
        vars_ = model.interm_vars if layer == "interm" else model.state_vars
        for k, rules in enumerate(per_var):
            entry = {"variable": name(model, vars_[k].name) + ("" if layer == "interm" else "'"),
                     "layer": "per-step" if layer == "interm" else "next"}
            firsts = np.full(batch.n, -1, np.int64)
            conds = {}
            for ri, cond, _outs, _tests in rules:
                c = np.broadcast_to(np.asarray(cond(batch), dtype=bool), (batch.n,))
                conds[ri] = c
                firsts[(firsts < 0) & c] = ri
            decided, others = [], []
            for ri, _cond, _outs, _tests in rules:
                rule = cpds[k].rules[ri]
                mass = float(prob[firsts == ri].sum())
                if mass > 0:
                    decided.append({"source": _loc(rule.source), "probability": mass,
                                    "distribution": dist_text(model, rule.dist),
                                    "condition": expr_text(model, rule.condition)})
                elif conds[ri].any():
                    winner = cpds[k].rules[int(firsts[int(np.flatnonzero(conds[ri])[0])])]
                    others.append({"source": _loc(rule.source), "why": f"matches, but the rule at {winner.source}"
                                   " decides first"})
                else:
                    part = failing_part(compiler, rule.condition, batch.take(np.zeros(1, np.int64)))
                    others.append({"source": _loc(rule.source),
                                   "why": "false: " + (expr_text(model, part) if part is not None else "?")})
            default_mass = float(prob[firsts < 0].sum())
            if default_mass > 0:
                entry["default"] = {"probability": default_mass, "rule": cpds[k].default.describe()
                                    + (" (a generated frame axiom)" if cpds[k].default.generated else ""),
                                    "source": _loc(cpds[k].default.source)}
            entry["decided_by"] = decided
            entry["not_matching"] = others
            r, idx, p = stepper.decide(layer, k, rules, cpds[k].default, tables[k], batch, a)
            batch, base, prob = stepper.branch(batch, base, prob, r, idx, p, layer, k, False)
            col = (batch.interm if layer == "interm" else batch.nxt)[:, k]
            dist: dict = {}
            for v, pr in zip(col, prob):
                dom = vars_[k].domain
                shown = "undefined" if v == len(dom) else name(model, dom[v])
                dist[shown] = dist.get(shown, 0.0) + float(pr)
            entry["result"] = dist
            variables.append(entry)
    rlayer, mode, terms = reward
    reward_terms = model.reward.terms
    matched = np.zeros(batch.n, dtype=bool)
    rentries = []
    for ti, cond in terms:
        c = np.broadcast_to(np.asarray(cond(batch), dtype=bool), (batch.n,))
        term = reward_terms[ti]
        new = c if mode is RewardMode.ADDITIVE else c & ~matched
        mass = float(prob[new].sum())
        value = expr_text(model, term.value)
        if mass > 0:
            rentries.append({"source": _loc(term.source), "value": value, "probability": mass, "pays": True})
        elif c.any():
            rentries.append({"source": _loc(term.source), "value": value, "pays": False,
                             "why": "matches, but an earlier reward rule is the first match"})
        else:
            part = failing_part(compiler, term.condition, batch.take(np.zeros(1, np.int64)))
            rentries.append({"source": _loc(term.source), "value": value, "pays": False,
                             "why": "false: " + (expr_text(model, part) if part is not None else "?")})
        matched |= c
    return variables, {"mode": mode.value, "rules": rentries}


def explain_text(result: dict) -> str:
    lines = [f"state {result['state']}" + ("  (terminal)" if result.get("terminal") else "")]
    if "actions" in result:
        for e in result["actions"]:
            mark = "admissible" if e["admissible"] else f"not admissible: {e.get('failed')} is false"
            lines.append(f"  {e['action']}: {mark}" + (f"  [{e['source']}]" if e["source"] else ""))
        return "\n".join(lines)
    lines.append(f"action {result['action']}" + ("" if result["admissible"] else
                 f"  (NOT admissible here: {result.get('why_not_admissible')} is false)"))
    for v in result["variables"]:
        res = ", ".join(f"{p:.4g}:{val}" for val, p in v["result"].items())
        lines.append(f"{v['variable']} ~ [{res}]")
        for d in v["decided_by"]:
            share = "" if d["probability"] >= 1 - 1e-12 else f" (on {d['probability']:.4g} of the branches)"
            lines.append(f"  decided by {d['source']}{share}: {d['distribution']}")
        if "default" in v:
            d = v["default"]
            share = "" if d["probability"] >= 1 - 1e-12 else f" (on {d['probability']:.4g} of the branches)"
            lines.append(f"  no rule matches{share}: it {d['rule']}" + (f" [{d['source']}]" if d["source"] else ""))
        grouped: dict = {}
        for o in v["not_matching"]:
            grouped.setdefault(o["source"], []).append(o["why"])
        for source, whys in grouped.items():
            more = f" (and {len(whys) - 1} more instance{'s' if len(whys) > 2 else ''} of it)" if len(whys) > 1 else ""
            lines.append(f"  not {source}: {whys[0]}{more}")
    lines.append(f"reward ({result['reward']['mode']})")
    for r in result["reward"]["rules"]:
        if r["pays"]:
            share = "" if r["probability"] >= 1 - 1e-12 else f" (on {r['probability']:.4g} of the branches)"
            lines.append(f"  pays {r['value']}: {r['source']}{share}")
        else:
            lines.append(f"  not {r['source']} ({r['value']}): {r['why']}")
    return "\n".join(lines)
