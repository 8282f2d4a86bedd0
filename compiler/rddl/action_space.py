"""The ``actions`` phase: the action variables and the joint actions an instance allows.

Each ground action fluent becomes an :class:`~.actions.ActionVar` (its values
and the index of its default); :class:`~.actions.JointActions` then
enumerates the joint actions under ``max-nondef-actions`` and the
preconditions (bounded by ``RddlOptions.max_joint_actions``), and each
action's residual precondition is renumbered to the variables' new order.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ...errors import GroundingError
from . import ast as A
from ..ir.expr import Layer, Ref
from ..ir.model import Action
from ..ir.bounds import ref_bounds_for
from .actions import ActionVar, JointActions
from .domains import Domains
from .ground import Universe
from .order import Order


@dataclass(frozen=True, slots=True)
class Actions:
    """The action variables, in the universe's order, and the joint actions, preconditions renumbered."""

    avars: tuple[ActionVar, ...]
    joint: tuple[Action, ...]


def action_space(instance: A.InstanceAST, u: Universe, domains: Domains, order: Order,
                 max_joint_actions: int) -> Actions:
    """The joint actions of ``instance``; more than ``max_joint_actions`` of them is an error."""
    avars = []
    for g, dom in zip(u.action, domains.action):
        default = u.default_value(g.decl)
        if default not in dom:
            raise GroundingError(f"the default {default} of the action fluent {g.name} is outside its range",
                                 g.decl.location)
        avars.append(ActionVar(g.name, g.args, tuple(dom), dom.index(default)))

    def domain_of(ref: Ref):
        if ref.layer in (Layer.CUR, Layer.NEXT):
            return domains.state[ref.index]
        return domains.interm[ref.index]

    enumerator = JointActions(avars, list(domains.preconditions), instance.max_nondef_actions, max_joint_actions,
                              ref_bounds_for(domain_of), f"instance {instance.name}", instance.location)
    joint = tuple(dataclasses.replace(a, precondition=order.renumber(a.precondition), source=instance.location)
                  for a in enumerator.enumerate())
    return Actions(tuple(avars), joint)
