"""Findings about rules, from what they did over the reachable pairs (:class:`.coverage.Coverage`).

* ``gap``: a variable whose default is "undefined" (``--no-frame-axioms``,
  ``symbio_undefined``, an RDDL cpf without a last branch) had no matching
  rule: HYPE drops it from the state;
* ``overlap``: two rules of one variable both matched with different
  distributions; the earlier decides, the later is dead there;
* ``shadowed-reward``: a reward rule that matched, but never as the first match;
* ``never-fires``: a rule that never decided (a variable rule never the first
  match, a reward rule never matching);
* ``probabilities``: a distribution that did not sum to one on a reachable pair
  (and DDC's ``finite/1`` probabilities the front end renormalised).

Each finding is about a clause: the ground instances of one clause (one
source location) are one rule for the author, and a clause fires when any of
its instances does.
"""

from __future__ import annotations

import re

import numpy as np

from ...errors import Location
from ..ir.model import DefaultKind, Model, RewardMode
from ..mdp.evaluate import Batch, Compiler, Tables
from .coverage import Coverage, Example
from .describe import dist_text, expr_text, failing_part
from .findings import Collector, name

_UNNORMALISED = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): the probabilities of this finite/1 sum to "
                           r"(?P<sum>\S+), not 1")


def _layer_rules(model: Model, layer: str, k: int):
    if layer == "interm":
        return model.interm_vars[k], model.interm_cpds[k].rules
    if layer == "next":
        return model.state_vars[k], model.next_cpds[k].rules
    terms = (model.reward if layer == "reward" else model.terminal_reward).terms
    return None, terms


def _all_keys(model: Model, terminal_layer: str):
    for k, cpd in enumerate(model.interm_cpds):
        for ri in range(len(cpd.rules)):
            yield ("interm", k, ri), cpd.rules[ri].source
    for k, cpd in enumerate(model.next_cpds):
        for ri in range(len(cpd.rules)):
            yield ("next", k, ri), cpd.rules[ri].source
    for ti, t in enumerate(model.reward.terms):
        yield ("reward", 0, ti), t.source
    if terminal_layer == "terminal":
        for ti, t in enumerate(model.terminal_reward.terms):
            yield ("terminal", 0, ti), t.source


def _why_not(model: Model, compiler: Compiler, key, example: Example | None) -> str:
    """`` (in the example, X fails)``: the first false part of the rule's condition there."""
    if example is None:
        return ""
    _var, rules = _layer_rules(model, key[0], key[1])
    row = np.array([example.state], dtype=np.int64)
    action = None
    if example.action is not None:
        action = np.array([model.actions[example.action].assignment], dtype=np.int64).reshape(1, -1)
    batch = Batch(row, action, np.zeros((1, len(model.interm_vars)), np.int64),
                  np.zeros((1, len(model.state_vars)), np.int64))
    # the example is a (state, action) pair: a part that reads the step's own values is not shown
    part = failing_part(compiler, rules[key[2]].condition, batch, state_only=True)
    if part is None:
        return ""
    return f"; in the example, {expr_text(model, part)} is false"


def rule_findings(model: Model, cov: Coverage, out: Collector, terminal_layer: str, warnings=()) -> None:
    compiler = Compiler(Tables(model))
    _gaps(model, cov, out)
    _overlaps(model, cov, out)
    _unused(model, cov, out, compiler, terminal_layer)
    _sums(model, cov, out, warnings)


def _gaps(model: Model, cov: Coverage, out: Collector) -> None:
    for (layer, k), ex in cov.gaps.items():
        var, cpd = ((model.interm_vars[k], model.interm_cpds[k]) if layer == "interm"
                    else (model.state_vars[k], model.next_cpds[k]))
        why = {DefaultKind.UNDEF: "it becomes undefined (HYPE drops it from the state)",
               DefaultKind.ERROR: "the model has no value for it (an error when solving)"}.get(
            cpd.default.kind, "it becomes undefined")
        # at the variable's first rule: where the missing rule belongs
        loc = (cpd.rules[0].source if cpd.rules else None) or var.source or cpd.default.source
        declared = ""
        if cpd.default.source is not None and cpd.default.source != loc and cpd.default.kind is DefaultKind.UNDEF:
            declared = f" (undefined by default: {cpd.default.source})"
        out.add("gap", loc, f"no rule of {name(model, var.name)} matches: {why}{declared}", ex,
                subject=name(model, var.name), group=loc)


def _overlaps(model: Model, cov: Coverage, out: Collector) -> None:
    for (early, late), ex in cov.overlaps.items():
        var, rules = _layer_rules(model, early[0], early[1])
        a, b = rules[early[2]], rules[late[2]]
        where = "another instance of this clause" if a.source == b.source else f"the rule at {a.source}"
        msg = (f"two rules of {name(model, var.name)} both match: {where} gives {dist_text(model, a.dist)}"
               f" first, so this one's {dist_text(model, b.dist)} is dead there")
        out.add("overlap", b.source, msg, ex, related=a.source, subject=name(model, var.name))


def _real_step_only(model: Model, rule) -> bool:
    """A rule that needs a state variable undefined that never is in a simulated step
    (``mission:t+1 ~ val(none) := \\+ mission:t ~= _``): it gives the real step's start value."""
    from ..ir.expr import And, Cmp, Const, Defined, Not, Or, Ref, Layer

    undef_state, _ = model.may_be_undefined()
    parts = rule.condition.args if isinstance(rule.condition, And) else (rule.condition,)
    for p in parts:
        if not isinstance(p, Not):
            continue
        arg = p.arg
        if isinstance(arg, Defined) and arg.ref.layer is Layer.CUR and not undef_state[arg.ref.index]:
            return True
        tests = arg.args if isinstance(arg, Or) else (arg,)
        if all(isinstance(t, Cmp) and t.op == "==" and isinstance(t.left, Ref) and isinstance(t.right, Const)
               for t in tests):
            ref_set = {t.left for t in tests}
            if len(ref_set) == 1:
                ref = next(iter(ref_set))
                if ref.layer is Layer.CUR and not undef_state[ref.index]:
                    dom = set(model.state_vars[ref.index].domain)
                    if dom <= {t.right.value for t in tests}:
                        return True
    return False


def _pays_at_stop(model: Model, key) -> bool:
    """A reward rule that holds only in stop states (``reward:t ~ val(100) := stop:t``)."""
    from ..ir.expr import FALSE, And, Or

    _var, terms = _layer_rules(model, key[0], key[1])
    cond = terms[key[2]].condition
    if model.terminal == FALSE:
        return False
    stops = model.terminal.args if isinstance(model.terminal, Or) else (model.terminal,)
    parts = cond.args if isinstance(cond, And) else (cond,)
    return cond == model.terminal or cond in stops or any(p == model.terminal or p in stops for p in parts)


def _unused(model: Model, cov: Coverage, out: Collector, compiler: Compiler, terminal_layer: str) -> None:
    overlapped = {late for (_early, late) in cov.overlaps}
    by_clause: dict = {}
    for key, loc in _all_keys(model, terminal_layer):
        group = loc if loc is not None else key
        by_clause.setdefault((key[0] in ("reward", "terminal"), group), []).append(key)
    stop_unreached = cov.terminal is None
    for (is_reward, group), keys in by_clause.items():
        if any(k in cov.fired for k in keys):
            continue
        if is_reward and stop_unreached and all(_pays_at_stop(model, k) for k in keys):
            continue  # the stop-unreachable finding says why
        matched = [k for k in keys if k in cov.matched]
        loc = group if isinstance(group, Location) else None
        if is_reward:
            if matched and model.reward.mode is RewardMode.FIRST_MATCH:
                ex = cov.matched[matched[0]]
                out.add("shadowed-reward", loc, "this reward rule matches only where an earlier reward rule is the"
                        " first match: it never pays", ex)
            else:
                ex = next((cov.evaluated[k] for k in keys if k in cov.evaluated), None)
                out.add("never-fires", loc, "this reward rule matches in no reachable state"
                        + ("" if ex is not None else " (no reachable pair has its action)")
                        + _why_not(model, compiler, keys[0] if ex is None else
                                   next(k for k in keys if k in cov.evaluated), ex), ex)
            continue
        var, rules = _layer_rules(model, keys[0][0], keys[0][1])
        if any(k in overlapped for k in keys):
            continue  # the overlap finding says where it is dead
        if all(_real_step_only(model, _layer_rules(model, k[0], k[1])[1][k[2]]) for k in keys):
            continue  # it applies at the real step, which gives the start state
        if matched:
            ex = cov.matched[matched[0]]
            out.add("never-fires", loc, f"this rule of {name(model, var.name)} matches only where an earlier"
                    " rule decides it: it never applies", ex, subject=name(model, var.name))
        else:
            evaluated = [k for k in keys if k in cov.evaluated]
            ex = cov.evaluated[evaluated[0]] if evaluated else None
            what = "" if evaluated else " (no reachable pair has its action)"
            out.add("never-fires", loc, f"this rule of {name(model, var.name)} matches in no reachable"
                    f" state{what}" + (_why_not(model, compiler, evaluated[0], ex) if evaluated else ""), ex,
                    subject=name(model, var.name))


def _sums(model: Model, cov: Coverage, out: Collector, warnings) -> None:
    for key, (total, ex) in cov.prob_sums.items():
        var, rules = _layer_rules(model, key[0], key[1])
        shown = "are negative or undefined" if total != total else f"sum to {total:.6g}, not 1"
        out.add("probabilities", rules[key[2]].source,
                f"the probabilities of this distribution of {name(model, var.name)} {shown}", ex,
                subject=name(model, var.name))
    # DDC renormalises finite/1 weights when it grounds; the front end says where it did
    fired_at = {}
    for key, loc in _all_keys(model, "reward"):
        if key in cov.fired and loc is not None:
            fired_at.setdefault((loc.file, loc.line), cov.fired[key])
    for warning in warnings:
        m = _UNNORMALISED.match(warning)
        if not m:
            continue
        loc = Location(m["file"], int(m["line"]), int(m["col"]))
        out.add("probabilities", loc, f"the probabilities of this finite/1 sum to {m['sum']}, not 1 (the compiler"
                " renormalises them)", fired_at.get((loc.file, loc.line)))
