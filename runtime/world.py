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
        self.spec = spec
        if spec is not None:
            kwargs = {} if max_states is None else {"max_states": max_states}
            self.own = {d.name: DomainSession(d, **kwargs) for d in spec.domains}

    def act(self, session: DomainSession, action: str) -> Outcome:
        """Carry out ``action`` in the world of ``session``'s domain; the session's state becomes the outcome."""
        world = session if self.own is None else self._world_of(session)
        sampler = world.sampler()
        a = world.action_index(action)
        nxt, reward = sampler.step(world.rows(), np.array([a]), self.rng)
        values = world.values_of(nxt[0])
        if world is session:
            session.state = values
        else:
            world.state = values
            mine = session.named()
            mine.update({k: v for k, v in world.named().items() if k in mine})
            session.set_state(mine)
        session.step += 1
        terminal = bool(sampler.terminal(nxt)[0])
        paid = float(reward[0]) + (float(sampler.terminal_reward(nxt)[0]) if terminal else 0.0)
        return Outcome(paid, terminal)

    def _world_of(self, session: DomainSession) -> DomainSession:
        """The world's session of ``session``'s domain, in the planner's state (by variable name).

        When the planner's domain has just begun (step 0: a new day, a
        hand-over), so does the world's, from its own start: what the world
        has and the planner lacks starts afresh with the episode.
        """
        world = self.own.get(session.spec.name)
        if world is None:
            raise UsageError(f"the world file {self.spec.path} has no domain {session.spec.name!r}"
                             f" (it has {', '.join(self.own)})")
        if session.step == 0:
            world.begin(session.named())
        else:
            known = world.named()
            known.update({k: v for k, v in session.named().items() if k in known})
            world.set_state(known)
        return world
