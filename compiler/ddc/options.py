"""The DDC front end's options (each one a ``symbio compile`` flag)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...options import option

# The grounding budget's defaults (see .budget). A variable with more ground
# values than this is past what an enumerated model can hold beside any other
# variable (value iteration tabulates the product of the domains; the shipped
# domains have at most 5 values per variable), and it is also the longest chain
# of +1 steps grounding follows before it stops, which takes about 2 s.
DEFAULT_MAX_VALUES = 2000
# About 1 KiB of Python objects per ground instance: 500,000 instances are half
# a gigabyte, 1,000 times what the largest shipped domain needs (415).
DEFAULT_MAX_INSTANCES = 500_000


@dataclass(frozen=True)
class DdcOptions:
    """What the DDC front end may be asked; the defaults are HYPE's meaning."""

    observations: str | None = option(
        None, "the observations of the real step (HYPE's list, key: value lines, or JSON)", metavar="FILE")
    reward_mode: str = option(
        "first_match", "first matching reward clause (HYPE) or the sum of all matching ones",
        flag="--reward", choices=("first_match", "additive"))
    frame_axioms: bool = option(
        True, "generate frame axioms; off: HYPE's 'undefined' for every variable without a rule",
        negative="--no-frame-axioms")
    grounder: str = option(
        "asp", "ground with clingo (Python where ASP cannot), or in Python only", choices=("asp", "python"))
    max_ground_values: int = option(
        DEFAULT_MAX_VALUES, "grounding stops (exit 7) past this many values of one variable", minimum=1)
    max_ground_instances: int = option(
        DEFAULT_MAX_INSTANCES, "grounding stops (exit 7) past this many ground clause instances", minimum=1)
    # not a flag: observations as text in any of the three formats (a session's
    # observations, which have no file); a file in ``observations`` wins
    observation_text: str | None = field(default=None, compare=True)
