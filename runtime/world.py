"""The simulated world a robot session acts in.

By default the world is the planning model itself: the next state is drawn
from the same CPDs the planner plans with. A world file (a robot file whose
domains have the same names, with models of their own) makes the world
differ from what the planner believes: people who refuse to help, grasps
that fail more often. The planner's state and the world's are matched by
variable name; what the world has and the planner lacks stays the world's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from .robot import RobotSpec
from .session import DomainSession


@dataclass(frozen=True)
class Outcome:
    """What one action did in the world."""

    reward: float
    terminal: bool     # the world's state is terminal after the step


class World:
    """Samples the effect of the robot's actions; one random stream for the whole run."""

    def __init__(self, rng: np.random.Generator, spec: RobotSpec | None = None, max_states: int | None = None):
        self.rng = rng
        self.own = None
        if spec is not None:
            kwargs = {} if max_states is None else {"max_states": max_states}
            self.own = {d.name: DomainSession(d, **kwargs) for d in spec.domains}

    def act(self, session: DomainSession, action: str) -> Outcome:
        """Carry out ``action`` in the world of ``session``'s domain; the session's state becomes the outcome."""
        if self.own is None:
            model_session = session
        else:
            model_session = self.own.get(session.spec.name)
            if model_session is None:
                raise UsageError(f"the world file has no domain {session.spec.name!r}")
            known = model_session.named()
            known.update({k: v for k, v in session.named().items() if k in known})
            model_session.set_state(known)
        sampler = model_session.sampler()
        a = model_session.action_index(action)
        nxt, reward = sampler.step(model_session.rows(), np.array([a]), self.rng)
        values = model_session.values_of(nxt[0])
        if self.own is not None:
            model_session.state = values
            mine = session.named()
            mine.update({k: v for k, v in model_session.named().items() if k in mine})
            session.set_state(mine)
        else:
            session.state = values
        session.step += 1
        terminal = bool(sampler.terminal(nxt)[0])
        paid = float(reward[0]) + (float(sampler.terminal_reward(nxt)[0]) if terminal else 0.0)
        return Outcome(paid, terminal)
