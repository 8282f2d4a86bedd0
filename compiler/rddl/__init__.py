"""The RDDL front end.

Phases, in order, each a function from frozen values to a frozen result:
``read`` (pyrddl, pyRDDLGym's parser as fallback, into one AST: ``ast``),
``grounded`` (the universe, on ``ground`` and ``fold``: grounding, constant
folding), ``cpfs`` (decision lists, on ``lift``: random sub-expressions to
CPD outcomes), ``domains`` (finite domains, the initial state), ``order``
(dependency order), ``reward`` (additive terms, termination),
``action_space`` (joint actions under the preconditions, on ``actions`` and
``bounds``) and ``assemble`` (the model). ``frontend`` runs them.
"""

from __future__ import annotations

from .options import RddlOptions

__all__ = ["RddlOptions", "FRONT_END"]


class RddlFrontEnd:
    """RDDL (IPPC 2011-2018), read with pyrddl or pyRDDLGym's parser."""

    name = "rddl"
    title = "RDDL, a domain file and an instance file"
    extensions = (".rddl",)
    options = RddlOptions
    takes_instance = True

    def recognises(self, head: str) -> bool:
        return "domain " in head and "{" in head and ("pvariables" in head or "requirements" in head)

    def compile(self, path: str, instance: str | None, options: RddlOptions):
        from ..frontends import Compiled
        from .frontend import compile_rddl

        timings: dict[str, float] = {}
        model, notes = compile_rddl(path, instance, options, timings)
        return Compiled(model, self.name, timings, tuple(notes))


FRONT_END = RddlFrontEnd()
