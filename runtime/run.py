"""``symbio run``: simulated days of a robot, decision after decision, in closed loop.

Each day starts in the robot file's start domain at its start state; the
robot decides, the world (:mod:`.world`) answers, hand-overs pass control
between domains. Requests arrive through the start domain's own dynamics
(people call the wandering robot); a mission that reaches its hand-over
back is completed, one still running when the day ends or past
``max_mission_steps`` is failed (and the robot goes back to the start
domain). Every step is one JSON line of the log, written and flushed as it
happens; with the same seed the log is the same byte for byte (wall-clock
times are left out of it unless asked for).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..compiler.ir.values import Compound, format_value
from .jsonlog import as_json_log
from .robot import RobotSpec
from .session import RobotSession
from .world import World


@dataclass
class Summary:
    days: int = 0
    steps: int = 0
    missions_completed: int = 0
    missions_failed: int = 0
    mission_steps: list = field(default_factory=list)
    reward: float = 0.0
    help_requests: dict = field(default_factory=dict)
    help_types: dict = field(default_factory=dict)
    latencies: list = field(default_factory=list)
    handovers: int = 0
    compilations: int = 0

    def to_json(self) -> dict:
        lat = np.array(self.latencies) if self.latencies else np.zeros(1)
        steps = self.mission_steps
        return {
            "days": self.days,
            "missions_completed": self.missions_completed,
            "missions_failed": self.missions_failed,
            "steps": self.steps,
            "steps_per_mission": {"mean": float(np.mean(steps)) if steps else None,
                                  "max": int(max(steps)) if steps else None},
            "reward": self.reward,
            "help_requests": dict(sorted(self.help_requests.items())),
            "help_types": dict(sorted(self.help_types.items())),
            "latency_s": {"p50": float(np.percentile(lat, 50)), "p95": float(np.percentile(lat, 95)),
                          "max": float(lat.max())},
            "handovers": self.handovers,
            "compilations": self.compilations,
        }


def help_request(label: str | None, persons: set) -> tuple[str, str] | None:
    """(help type, person) of an action that asks a person: ``ask_help(coke,robert)`` -> (ask_help, robert)."""
    if not label or not label.startswith("ask"):
        return None
    kind = label.split("(", 1)[0]
    args = label[len(kind) + 1:-1].split(",") if "(" in label else []
    person = next((a.strip() for a in reversed(args) if a.strip().lstrip("@") in persons), "?")
    return kind, person.lstrip("@")


def _persons(session: RobotSession) -> set:
    """Names that some domain's state variables take as their argument and some action names: the people."""
    out = set()
    for d in session.domains.values():
        style = "rddl" if d.model.language == "rddl" else "prolog"  # RDDL's @lynda, unquoted
        for v in d.model.state_vars:
            if isinstance(v.name, Compound):
                out.update(format_value(a, style).lstrip("@") for a in v.name.args)
    return out


def run_days(robot: RobotSpec, days: int, seed: int, steps_per_day: int = 100, max_mission_steps: int = 40,
             log=None, world: RobotSpec | None = None, log_times: bool = False, progress=None,
             session: RobotSession | None = None) -> Summary:
    """Simulate ``days`` days; write one JSON line per step to ``log`` if given.

    ``session`` is a RobotSession of ``robot`` already compiled (the CLI
    compiles before it draws its progress bar), else one is made.

    ``log`` is a :class:`~.jsonlog.JsonLog` (each line one ``os.write``) or a
    text stream (written and flushed line by line).
    """
    log = as_json_log(log)
    session = session if session is not None else RobotSession(robot)
    rng = np.random.default_rng(seed)
    sim = World(rng, world)
    persons = _persons(session)
    summary = Summary()
    start = robot.start
    for day in range(days):
        session.reset()
        mission_start = None
        for _ in range(steps_per_day):
            step = session.decide(seed=int(rng.integers(2**31)))
            summary.latencies.append(step.time_s)
            summary.steps += 1
            if step.action is None:  # terminal with no hand-over: the day is over for this domain
                break
            outcome = sim.act(session.session, step.action)
            summary.reward += outcome.reward
            asked = help_request(step.action, persons)
            if asked is not None:
                summary.help_types[asked[0]] = summary.help_types.get(asked[0], 0) + 1
                summary.help_requests[asked[1]] = summary.help_requests.get(asked[1], 0) + 1
            entry = {"day": day, "domain": step.domain, "step": step.step, "state": step.state,
                     "action": step.action, "q": step.q, "reward": outcome.reward}
            if log_times:
                entry["time_s"] = step.time_s
            passed = session.handover()
            if passed is not None:
                entry["handover"] = list(passed)
                summary.handovers += 1
                if passed[1] != start and mission_start is None:
                    mission_start = summary.steps
                elif passed[1] == start and mission_start is not None:
                    summary.missions_completed += 1
                    summary.mission_steps.append(summary.steps - mission_start)
                    mission_start = None
            elif mission_start is not None and summary.steps - mission_start >= max_mission_steps:
                summary.missions_failed += 1
                entry["aborted"] = True
                session.switch(start)
                mission_start = None
            if log is not None:
                log.write(entry)
        if mission_start is not None:
            summary.missions_failed += 1
        summary.days += 1
        if progress is not None:
            progress(day)
    summary.compilations = sum(d.compilations for d in session.domains.values())
    return summary
