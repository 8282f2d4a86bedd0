"""The DDC front end's options (each one a ``symbio compile`` flag)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...options import option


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
    # not a flag: observations as text in any of the three formats (a session's
    # observations, which have no file); a file in ``observations`` wins
    observation_text: str | None = field(default=None, compare=True)
