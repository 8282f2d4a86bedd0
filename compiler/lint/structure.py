"""Findings about actions, the stop condition, variables and RDDL's cpfs and invariants.

* ``never-admissible``: actions applicable in no state reachable from the
  start (one finding per ``adm`` clause / action precondition, naming them);
* ``stop-unreachable``: a terminal condition that holds in no reachable state;
* ``unread-variable``: a state or per-step variable no rule, precondition,
  reward or stop condition reads (its own rules reading its previous value
  do not count);
* ``action-independent`` (RDDL): a cpf whose outcome reads no action
  fluent, directly or through the interm and next-state fluents it reads;
* ``invariant`` (RDDL): a state-invariant false in a reachable state.
"""

from __future__ import annotations

import numpy as np

from ..ir.expr import Layer, refs
from ..ir.model import Model
from ..mdp.evaluate import Batch, Compiler, Tables
from .coverage import Coverage, Example
from .describe import expr_text, failing_part
from .findings import Collector, name
from .reach import initial_rows


def _start(model: Model, action: int | None = None) -> Example:
    return Example(tuple(int(x) for x in initial_rows(model)[0]), action)


def action_findings(model: Model, cov: Coverage, out: Collector) -> None:
    compiler = Compiler(Tables(model))
    start = initial_rows(model)[:1]
    never = [a for a in range(len(model.actions)) if a not in cov.applicable]
    by_loc: dict = {}
    for a in never:
        by_loc.setdefault(model.actions[a].source, []).append(a)
    for loc, acts in by_loc.items():
        labels = [model.action_label(a) for a in acts]
        shown = ", ".join(labels[:6]) + (f" and {len(labels) - 6} more" if len(labels) > 6 else "")
        a = acts[0]
        why = ""
        if start.shape[0]:
            batch = Batch(start, np.array([model.actions[a].assignment], dtype=np.int64).reshape(1, -1))
            part = failing_part(compiler, model.actions[a].precondition, batch)
            if part is not None:
                why = f"; at the start, {expr_text(model, part)} is false"
        out.add("never-admissible", loc, f"never admissible in a state reachable from the start: {shown}{why}",
                _start(model, a), subject=labels[0], group=loc, count=len(acts))


def stop_findings(model: Model, cov: Coverage, out: Collector) -> None:
    from ..ir.expr import FALSE

    if model.terminal == FALSE:
        if model.terminal_source is not None:
            out.add("stop-unreachable", model.terminal_source, "the stop condition can never hold: no instance of"
                    " it grounds (a value it tests is never set?)", _start(model))
        return
    if cov.terminal is not None:
        return
    out.add("stop-unreachable", model.terminal_source, "the stop condition holds in no state reachable from the"
            f" start: {expr_text(model, model.terminal)}", _start(model))


def _reads(model: Model):
    """Per (layer, index) of a state or per-step variable, whether anything but its own rules reads it."""
    read = set()

    def scan(e, own=None):
        for r in refs(e):
            layer = "interm" if r.layer is Layer.INTERM else ("state" if r.layer in (Layer.CUR, Layer.NEXT) else None)
            if layer is not None and (layer, r.index) != own:
                read.add((layer, r.index))

    for a in model.actions:
        scan(a.precondition)
    for layer, cpds in (("interm", model.interm_cpds), ("state", model.next_cpds)):
        for k, cpd in enumerate(cpds):
            for rule in cpd.rules:
                for e in [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]:
                    scan(e, (layer, k))
    for reward in (model.reward, model.terminal_reward):
        for t in reward.terms:
            scan(t.condition)
            scan(t.value)
    scan(model.terminal)
    for inv in model.invariants:
        scan(inv.condition)
    return read


def variable_findings(model: Model, out: Collector) -> None:
    """A finding per declaration (first rule) all of whose ground variables nothing reads."""
    read = _reads(model)
    groups: dict = {}
    for layer, variables, cpds in (("state", model.state_vars, model.next_cpds),
                                   ("interm", model.interm_vars, model.interm_cpds)):
        for k, var in enumerate(variables):
            if not cpds[k].rules:
                continue
            loc = var.source or cpds[k].rules[0].source
            groups.setdefault(loc, []).append((layer, k, var))
    for loc, members in groups.items():
        if any((layer, k) in read for layer, k, _var in members):
            continue
        shown = name(model, members[0][2].name)
        out.add("unread-variable", loc, f"{shown} is set and never read (no rule, precondition, reward or stop"
                " condition tests it)", subject=shown, group=loc, count=len(members))


def action_dependence(model: Model) -> tuple[list[bool], list[bool]]:
    """Whether each interm and next-state CPD reads an action, directly or through what it reads."""
    interm = [False] * len(model.interm_vars)
    nxt = [False] * len(model.state_vars)

    def depends(cpd) -> bool:
        for rule in cpd.rules:
            for e in [rule.condition] + [x for o in rule.dist.outcomes for x in (o.prob, o.value)]:
                for r in refs(e):
                    if r.layer is Layer.ACTION:
                        return True
                    if r.layer is Layer.INTERM and interm[r.index]:
                        return True
                    if r.layer is Layer.NEXT and nxt[r.index]:
                        return True
        return False

    for k, cpd in enumerate(model.interm_cpds):  # evaluation order: reads of earlier ones only
        interm[k] = depends(cpd)
    for j, cpd in enumerate(model.next_cpds):
        nxt[j] = depends(cpd)
    return interm, nxt


def rddl_findings(model: Model, cov: Coverage, out: Collector) -> None:
    if model.language != "rddl":
        return
    _interm, nxt = action_dependence(model)
    groups: dict = {}
    for j, var in enumerate(model.state_vars):
        cpd = model.next_cpds[j]
        if cpd.default.generated:
            continue  # no cpf (--persistence)
        loc = cpd.rules[0].source if cpd.rules else (cpd.default.source or var.source)
        groups.setdefault(loc, []).append(j)
    for loc, members in groups.items():
        if any(nxt[j] for j in members):
            continue  # a cpf is one formula: some ground instance reads the action
        shown = name(model, model.state_vars[members[0]].name)
        out.add("action-independent", loc, f"the cpf of {shown}' never reads an action (directly or through the"
                " fluents it reads): no action changes its outcome", subject=shown, group=loc, count=len(members))
    for i, ex in cov.invariants.items():
        inv = model.invariants[i]
        out.add("invariant", inv.source, f"the state-invariant {expr_text(model, inv.condition)} is violated in a"
                " reachable state", ex)
