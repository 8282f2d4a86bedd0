"""``symbio compile --explain``: what each generated frame axiom covers.

A generated default (a frame axiom) applies to a variable whenever none of
its written rules matches. For each such axiom this lists the actions for
which it can apply: statically, every action whose specialised decision list
does not end in an unconditional rule; after enumeration, exactly the actions
for which it applied in some reachable state (with the number of branches).
"""

from __future__ import annotations

from .ir.expr import TRUE
from .mdp.flatten import FlatModel, specialize_cpd
from .ir.values import format_value


def frame_axiom_report(model, flat: FlatModel | None = None) -> list[dict]:
    doms = [v.domain for v in model.action_vars]
    report = []
    for layer, index, default in model.frame_axioms:
        if layer == "next":
            var, cpd, col = model.state_vars[index], model.next_cpds[index], index
        else:
            var, cpd, col = model.interm_vars[index], model.interm_cpds[index], len(model.state_vars) + index
        covered, applied = [], None
        if flat is not None and flat.default_hits is not None:
            hits = flat.default_hits[:, col]
            covered = [model.action_label(a) for a in range(len(model.actions)) if hits[a] > 0]
            applied = int(hits.sum())
        else:
            for a, action in enumerate(model.actions):
                spec = specialize_cpd(cpd, action.assignment, doms)
                if not (spec.rules and spec.rules[-1].condition == TRUE):
                    covered.append(model.action_label(a))
        report.append(
            {
                "variable": format_value(var.name),
                "layer": "state" if layer == "next" else "per-step",
                "rule": default.describe() + " when no written rule matches",
                "default": default.kind.value,
                "covers_actions": covered,
                "applied": applied,
                "source": None if default.source is None else str(default.source),
            }
        )
    return report
