"""The DDC front end (HYPE's Dynamic Distributional Clauses).

Phases, in order: ``program`` (clauses, includes, classification) and
``observations``; ``rules`` (timed clauses in normal form); ``ground`` and
``asp`` (relaxed-reachability grounding); ``dist``, ``frame``, ``conditions``,
``lower`` and ``root`` (distributions, frame axioms, instance conditions,
instances to IR entries, the real step's state); ``sensors`` runs the
observation rules backwards (a state's observations, for sessions). ``frontend`` runs
them; ``prolog`` holds the Prolog reader and engine they share.
"""

from __future__ import annotations

import re

from .options import DdcOptions

__all__ = ["DdcOptions", "FRONT_END"]

# what only Prolog-like clause text has: a neck, a distributional or timed head
_CLAUSE_MARKS = re.compile(r":-|<-|:=|~=|\w\s*~\s*\w|\)\s*:\s*t\b|\w:t\b")


class DdcFrontEnd:
    """HYPE's Dynamic Distributional Clauses."""

    name = "ddc"
    title = "DDC, HYPE's Dynamic Distributional Clauses"
    extensions = (".pl", ".ddc", ".pro")
    options = DdcOptions
    takes_instance = False

    def recognises(self, head: str) -> bool:
        return bool(_CLAUSE_MARKS.search(head))

    def compile(self, path: str, instance: str | None, options: DdcOptions):
        from ..frontends import Compiled
        from .frontend import compile_ddc

        timings: dict[str, float] = {}
        model, notes, warnings = compile_ddc(path, options, timings)
        return Compiled(model, self.name, timings, tuple(notes), tuple(warnings))


FRONT_END = DdcFrontEnd()
