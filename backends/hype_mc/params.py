"""The HYPE planner's parameters, named plainly, with their defaults and checks.

HYPE's own ``setparam/19`` takes its parameters positionally; the names here
map onto it as follows (defaults from the HYPE domains written for the seed
paper and from the seed paper's runs):

============================  ==============================  =========================
here                          HYPE (``setparam`` argument)    default
============================  ==============================  =========================
``episodes``                  N of ``executedplan_step``      300 (seed paper)
``depth``                     UsedD (the planning horizon)    model's horizon, else 10
``discount``                  Discount                        model's discount
``eps_start``                 "explore in the beginning"      0.25
``eps_end``                   "explore in the end"            0.05
``previous_episodes``         Limit_previous_episodes         100
``decay``                     Decay                           0.015
``first_step_ratio``          Ratio                           1.0
``storing``                   Storing (``max``)               ``auto``
``exec_action``               ExecAction                      ``most``
``seed``                      (none: HYPE is not seeded)      None
``unseen``                    (symbio)                        ``explore``
============================  ==============================  =========================

``first_step_ratio`` is HYPE's "ratio of the samples reserved for the first
action"; HYPE's domains pass 1.0 and, in one test domain, 50, so symbio reads
it as a multiplier: the first decision of a session runs
``round(episodes * first_step_ratio)`` episodes, later ones ``episodes``
(they start from the stored episodes when they can). This reading is
symbio's; HYPE's own planning code was not available to check it.

HYPE's code names its two exploration probabilities ``Epsilon_min`` and
``Epsilon_max`` in an order swapped against the comments of the domains that
set them; symbio follows the documented intent: exploration starts at
``eps_start`` (high) and moves linearly to ``eps_end`` (low) over the episodes
of one call.

``exec_action="most"`` returns the root action that was greedy at the start of
the most episodes (HYPE's ``most``), ``best`` the one with the best final
estimate; ``most`` is the default because it is the steadier of the two: on
the seed paper's case studies it agrees with value iteration in 20 of 20
seeds at every clear-gap step, ``best`` only in 16 of 20 at wandering step 1
(whose gap is 3.0 against estimates spread by 3-4).

The defaults of ``storing``, ``exec_action``, ``unseen`` and
``eps_start/eps_end`` were chosen across domains, not on the case studies
alone (issue 12; ``benchmarks/hype_defaults.py``, the figures in
``benchmarks/README.md``): each alternative, one at a time, against VI at the
clear-gap decisions of the case studies and of every IPPC instance that
enumerates (20 seeds each), and in closed loop on IPPC 2011 instances of six
domains and the case-study states (scored by the decisions' losses against
VI's Q). ``bellman`` and ``return`` storing lose on most domains (mean score
0.65 and 0.62 against ``max``'s 0.86: their root estimates spread 3-20 times
more at depth 40); ``renormalise`` loses the case studies (0.89 against
0.99) and ``eps_start=0.1, eps_end=0.01`` Navigation (0.59 against 0.94).
``best``, ``optimistic`` and more exploration (0.5 to 0.1 or 0.05) win some
IPPC domains (``eps_start=0.5, eps_end=0.05`` scores 0.93 against 0.90 over
the five domains played 3-10 episodes, most of it in SkillTeaching), but
each takes VI's action at the case studies' wandering step 1 (a clear gap)
in only 7-16 of 20 seeds, and none fixes all five goal-reaching starts
(CrossingTraffic, Navigation) where the defaults fall short: there the
lever is the number of episodes (1,000 agree 20/20), so none of them is the
default.

``storing="auto"`` (the default) is ``max`` wherever a state can be met
again, bellman where it cannot. On every finite kernel (flat, factored) it
*is* ``max``, bit for bit. On the lazy path it is ``max`` at states drawn
from an enumerated (finite) successor distribution, and at states a
continuous draw made (the pair's successors are not enumerable: on a
domain like coke_pose.pl every state) the bellman backup, with three
additions, each measured on coke_pose.pl against VI on its discretised
twin (4 and 8 steps, 8-12 seeds of 200 episodes, ``tests/test_coke_pose.py``):

* there ``max`` keeps the upper tail of noisy returns -- no two samples
  share a state, so nothing averages it -- and the stored values run 1.4-4
  above the twin's at every level; bellman alone runs low instead (-1 at
  3 steps to go, -23 at the root's level at 8): each value was the best
  estimate when its episode stored it, resting on the first, exploring
  episodes' returns. So the stored values of such states are backed up
  again bottom-up (a *sweep*) after 25, 50, 100, 200, ... episodes and at
  the end (the levels then within 1.6 of the twin's), and ``most`` counts
  the root's greedy choices since the last sweep;
* each root action keeps at least half its share of the root's ring
  (``ROOT_FLOOR``): no sample of one action helps another's estimate there,
  and at HYPE's 5-25 % exploration a rarely taken action had 1-3 samples
  (its estimate 5-11 off);
* the sweeps give each value the standard error of the estimate it is, and
  the root's standard errors add them (:mod:`.estimator`), so they cover
  the error of the values below; the coverage that ``unseen="explore"``
  reads is, for a drawn successor, the importance-sampling estimate of the
  successor mass near the stored samples (:class:`.kernels.LazyKernel`).

Against the twin the seed means of every Q then lie within 1.7 of their
standard errors, each decision's estimates within 4 of its own. ``max``
stays the finite kernels' backup: ``bellman`` and ``return`` lose there
(below). With ``storing`` given explicitly, none of the three additions apply.

``unseen`` decides how the mass of p(.|s,a) that falls on no stored next
state is valued: ``renormalise`` (HYPE: it is renormalised away),
``optimistic`` (at the maxV bound, everywhere) or ``explore`` (the default:
at the bound while choosing actions, renormalised in the stored values and
the reported estimates). On the flat path a terminal successor's share is
always exact (its reward is known; HYPE estimates it from samples too).

Beyond HYPE: ``deadline`` (seconds, anytime; counted from the start of the
solve call, so building the flat model in a session's first decision counts,
and at least one episode always runs), ``reuse`` (keep the stored
episodes between decisions), ``mode`` (``auto``, ``flat``, ``factored``: how
p(s'|s,a) is evaluated), ``max_value`` (overrides the domain's maxV) and
``flat_limit`` (the most states the flat fast path enumerates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ...errors import UsageError
from ...options import option

STORING = ("auto", "max", "return", "bellman")
EXEC_ACTION = ("best", "most")
MODES = ("auto", "flat", "factored")
UNSEEN = ("renormalise", "explore", "optimistic")
ENGINES = ("auto", "numba", "python")
DEFAULT_DEPTH = 10
FLAT_LIMIT = 100_000


@dataclass(frozen=True)
class HypeParams:
    """Everything one planning call of :class:`~.planner.HypePlanner` reads."""

    episodes: int = 300
    depth: int = DEFAULT_DEPTH
    discount: float = 0.9
    eps_start: float = 0.25
    eps_end: float = 0.05
    previous_episodes: int = 100
    decay: float = 0.015
    first_step_ratio: float = 1.0
    storing: str = "auto"
    exec_action: str = "most"
    seed: int | None = None
    deadline: float | None = None
    reuse: bool = True
    mode: str = "auto"
    unseen: str = "explore"
    max_value: float | None = None
    flat_limit: int = FLAT_LIMIT
    engine: str = "auto"

    def __post_init__(self):
        def bad(name, why):
            raise UsageError(f"hype: --{name.replace('_', '-')} {why} (got {getattr(self, name)!r})")

        if not isinstance(self.episodes, int) or self.episodes < 1:
            bad("episodes", "must be a positive integer")
        if not isinstance(self.depth, int) or self.depth < 1:
            bad("depth", "must be a positive integer")
        if not 0 < self.discount <= 1:
            bad("discount", "must be in (0, 1]")
        for name in ("eps_start", "eps_end"):
            if not 0 <= getattr(self, name) <= 1:
                bad(name, "must be a probability in [0, 1]")
        if not isinstance(self.previous_episodes, int) or self.previous_episodes < 1:
            bad("previous_episodes", "must be a positive integer")
        if not 0 <= self.decay < 1:
            bad("decay", "must be in [0, 1)")
        if not (self.first_step_ratio > 0 and math.isfinite(self.first_step_ratio)):
            bad("first_step_ratio", "must be a positive number")
        if self.storing not in STORING:
            bad("storing", f"must be one of {', '.join(STORING)}")
        if self.exec_action not in EXEC_ACTION:
            bad("exec_action", f"must be one of {', '.join(EXEC_ACTION)}")
        if self.deadline is not None and not self.deadline > 0:
            bad("deadline", "must be a positive number of seconds")
        if self.mode not in MODES:
            bad("mode", f"must be one of {', '.join(MODES)}")
        if self.unseen not in UNSEEN:
            bad("unseen", f"must be one of {', '.join(UNSEEN)}")
        if self.max_value is not None and not math.isfinite(self.max_value):
            bad("max_value", "must be a finite number")
        if self.engine not in ENGINES:
            bad("engine", f"must be one of {', '.join(ENGINES)}")
        if not isinstance(self.flat_limit, int) or self.flat_limit < 1:
            bad("flat_limit", "must be a positive integer")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_options(cls, options: dict, **given) -> "HypeParams":
        """Parameters from ``SolveSettings.options`` (unknown names are an error)."""
        known = set(cls.names())
        unknown = sorted(set(options) - known)
        if unknown:
            raise UsageError(f"hype: unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        values = {k: v for k, v in options.items() if v is not None}
        values.update({k: v for k, v in given.items() if v is not None})
        return cls(**values)


@dataclass(frozen=True)
class HypeOptions:
    """HYPE's options on the command line (``None``: the default of :class:`HypeParams`)."""

    episodes: int | None = option(None, "episodes per decision (300)", minimum=1)
    deadline: float | None = option(
        None, "return the best action after SEC seconds of the call (anytime)", minimum=0, exclusive_minimum=True,
        metavar="SEC")
    eps_start: float | None = option(None, "exploration probability of the first episode (0.25)", minimum=0, maximum=1)
    eps_end: float | None = option(None, "exploration probability of the last episode (0.05)", minimum=0, maximum=1)
    previous_episodes: int | None = option(None, "samples per depth the estimate uses (100)", minimum=1)
    decay: float | None = option(None, "weight decay per episode of age (0.015)", minimum=0)
    first_step_ratio: float | None = option(
        None, "episodes of a session's first decision, as a multiple of --episodes (1.0)", minimum=0,
        exclusive_minimum=True)
    storing: str | None = option(None, "how episode values are backed up (auto: HYPE's max where a state can"
                                 " be met again, else bellman)", choices=STORING)
    exec_action: str | None = option(None, "the best root action, or the one most often best (most)",
                                     choices=EXEC_ACTION)
    unseen: str | None = option(None, "how successor mass no sample reached is valued (explore)", choices=UNSEEN)
    mode: str | None = option(None, "likelihoods from the flat tables, the factored model, or whichever fits (auto)",
                              flag="--hype-mode", choices=MODES)
    max_value: float | None = option(None, "the optimistic value bound (overrides the domain's maxV)")
    engine: str | None = option(None, "run the flat path's episodes compiled (numba, when installed) or"
                                " interpreted (auto)", flag="--hype-engine", choices=ENGINES)
