"""``symbio check``: a lint that evaluates a compiled model over its reachable (state, action) pairs.

:func:`check` compiles the model (an unread observation becomes a finding,
and the check goes on with the other observations), explores it
(:mod:`.reach`: exactly within a state budget, else by sampled rollouts,
recording what every rule did: :mod:`.coverage`), and turns what it saw
into findings (:mod:`.rules`, :mod:`.structure`, :mod:`.observations`),
each at the ``file:line`` of its rule with one example state and action.
:mod:`.report` prints them (text or JSON) and marks those a ``check:
intended KIND`` comment on the rule's line (or the line before) explains.
:mod:`.explain` answers ``symbio explain``: which rule decided every
variable in one (state, action) pair, and why the others did not.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from .findings import KINDS, Collector, Finding
from .reach import DEFAULT_EPISODES, DEFAULT_MAX_STATES, Exploration, explore
from .report import Report, mark_intended

__all__ = ["KINDS", "DEFAULT_EPISODES", "DEFAULT_MAX_STATES", "Finding", "Report", "Settings", "check", "check_model"]


@dataclass(frozen=True)
class Settings:
    max_states: int = DEFAULT_MAX_STATES
    episodes: int = DEFAULT_EPISODES
    seed: int = 0
    sample: bool = False


def check(path: str, instance: str | None = None, options=None, settings: Settings = Settings()) -> Report:
    """Compile ``path`` (and ``instance``) with front-end ``options`` (a mapping) and lint the model."""
    from .observations import compile_reporting_observations

    t0 = time.perf_counter()
    compiled, unread = compile_reporting_observations(path, instance, options)
    report = check_model(compiled.model, settings, compiled.warnings, unread)
    return Report(report.findings, report.exploration, time.perf_counter() - t0, compiled)


def check_model(model, settings: Settings = Settings(), warnings=(), extra: tuple[Finding, ...] = ()) -> Report:
    """Lint a compiled model; ``warnings`` are the front end's (DDC's renormalised probabilities)."""
    from .coverage import reward_key_layer
    from .rules import rule_findings
    from .structure import action_findings, rddl_findings, stop_findings, variable_findings

    t0 = time.perf_counter()
    exploration: Exploration = explore(model, settings.max_states, settings.episodes, settings.seed,
                                       settings.sample)
    out = Collector(model)
    cov = exploration.coverage
    rule_findings(model, cov, out, reward_key_layer(model), warnings)
    action_findings(model, cov, out)
    stop_findings(model, cov, out)
    variable_findings(model, out)
    rddl_findings(model, cov, out)
    findings = mark_intended(sorted(list(extra) + out.findings(), key=Finding.sort_key))
    return Report(findings, exploration, time.perf_counter() - t0, None)
