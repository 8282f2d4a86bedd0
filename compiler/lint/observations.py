"""``unread-observation``: an observation no rule reads.

Compiling refuses such an observation (a typo in its name is the likely
cause); the check reports each one at its line instead, then compiles with
the other observations, so the rest of the domain is still checked from
the start state they give.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from ...errors import UnreadObservationError
from .findings import Finding


def compile_reporting_observations(path: str, instance: str | None, options) -> tuple[object, tuple[Finding, ...]]:
    """``compile_file``'s result and a finding per unread observation."""
    from .. import compile_file

    try:
        return compile_file(path, instance, options), ()
    except UnreadObservationError as err:
        given = dict(options) if isinstance(options, Mapping) else {}
        source = given.get("observations")
        if not source:
            raise
        from ..ddc.observations import observations_text, read_observations

        findings = tuple(
            Finding("unread-observation", loc, f"no rule reads the observation {text} (a typo in its name, or a"
                    " value no observation rule accepts?); checked without it", subject=text)
            for text, loc in err.unread
        )
        from .. import front_end_options
        from ..frontends import detect

        given.pop("observations")
        opts = front_end_options(detect(path), given)
        text = observations_text(read_observations(source), [loc for _t, loc in err.unread])
        opts = dataclasses.replace(opts, observations=None, observation_text=text)
        return compile_file(path, instance, opts), findings
