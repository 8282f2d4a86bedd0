"""What ``symbio check`` reports: a finding per defect, each where it was written.

A :class:`Finding` has a kind (one of :data:`KINDS`), the ``file:line`` of
the rule (clause, cpf, action, variable) it is about, a message, and one
concrete example: a reachable state and an action (none for a property of a
state alone, a stop condition or an invariant). Findings about several
ground instances of one clause are one finding (``count`` says how many).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import Location
from ..ir.model import Model
from ..ir.values import format_value
from ..mdp.flatten import describe_values
from .coverage import Example

KINDS = {
    "gap": "a variable no rule defines in a reachable state, where it drops out (HYPE's undefined)",
    "overlap": "two rules of a variable both match with different distributions: the later is dead there",
    "shadowed-reward": "a reward rule that matches only where an earlier reward rule is the first match",
    "never-fires": "a rule that never decides its variable (or the reward) in a reachable state",
    "never-admissible": "an action that is applicable in no state reachable from the start",
    "stop-unreachable": "a stop (terminal) condition that holds in no reachable state",
    "probabilities": "a distribution whose probabilities do not sum to one after grounding",
    "unread-observation": "an observation no rule reads",
    "unread-variable": "a variable that is set and never read",
    "action-independent": "an RDDL cpf whose outcome never depends on the action",
    "invariant": "an RDDL state-invariant violated in a reachable state",
}


@dataclass(frozen=True)
class Finding:
    kind: str
    location: Location | None
    message: str
    state: str | None = None        # the example state, in the domain's syntax
    action: str | None = None       # the example action
    related: Location | None = None  # the other rule (an overlap's earlier rule)
    count: int = 1                  # ground instances this finding stands for
    subject: str | None = None      # the variable, action or observation it is about
    intended: str | None = None     # the reason a `check: intended` comment gives

    def sort_key(self):
        loc = self.location
        return (loc.file if loc else "", loc.line if loc else 0, loc.col if loc else 0, self.kind, self.message)

    def to_json(self) -> dict:
        out = {
            "kind": self.kind,
            "location": None if self.location is None else str(self.location),
            "file": None if self.location is None else self.location.file,
            "line": None if self.location is None else self.location.line,
            "message": self.message,
            "state": self.state,
            "action": self.action,
            "count": self.count,
        }
        if self.subject is not None:
            out["subject"] = self.subject
        if self.related is not None:
            out["related"] = str(self.related)
        if self.intended is not None:
            out["intended"] = self.intended
        return out


@dataclass
class Collector:
    """Findings grouped by (kind, location): the first one kept, the rest counted."""

    model: Model
    groups: dict = field(default_factory=dict)

    def add(self, kind: str, location: Location | None, message: str, example: Example | None = None,
            related: Location | None = None, subject: str | None = None, group=None, count: int = 1) -> None:
        key = (kind, location, related) if group is None else (kind, group)
        if key in self.groups:
            f = self.groups[key]
            self.groups[key] = Finding(f.kind, f.location, f.message, f.state, f.action, f.related, f.count + count,
                                       f.subject)
            return
        state = action = None
        if example is not None:
            state = describe_values(self.model, example.state)
            action = None if example.action is None else self.model.action_label(example.action)
        self.groups[key] = Finding(kind, location, message, state, action, related, count, subject)

    def findings(self) -> list[Finding]:
        return sorted(self.groups.values(), key=Finding.sort_key)


def style(model: Model) -> str:
    return "rddl" if model.language == "rddl" else "prolog"


def name(model: Model, value) -> str:
    return format_value(value, style(model))
