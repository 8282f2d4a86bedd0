"""The RDDL front end: domain and instance text to the grounded IR.

The phases, each a function that takes the values it needs and returns a
frozen one, each under a named timer (``symbio compile --timings``):

1. ``read``     :mod:`.read`         pyrddl (or pyRDDLGym's parser) to the AST
2. ``ground``   :mod:`.grounded`     types, objects, non-fluents, ground variables (:class:`.Grounded`)
3. ``cpfs``     :mod:`.cpfs`         every cpf to a decision list with finite outcomes (:class:`.Cpfs`)
4. ``domains``  :mod:`.domains`      finite values of every variable, the initial state (:class:`.Domains`)
5. ``order``    :mod:`.order`        intermediates and next-state variables in dependency order (:class:`.Order`)
6. ``reward``   :mod:`.reward`       additive reward terms, termination (:class:`.RewardPart`)
7. ``actions``  :mod:`.action_space` joint actions under max-nondef-actions and the preconditions (:class:`.Actions`)

and then :func:`.assemble.assemble` lays the results out as the model.

What RDDL means is kept: every state fluent needs a cpf (the CPD default is
``ERROR``) unless ``RddlOptions.persistence`` asks for generated frame
axioms (``PERSIST``, ``generated=True``); a cpf whose last branch keeps the
fluent's value (``else running(?x)``) becomes the author's own ``PERSIST``
default. Rewards are additive (``RewardMode.ADDITIVE``), split into their
top-level terms. Joint-action labels: see :mod:`.actions`.
"""

from __future__ import annotations

from ..ir.model import Model
from ..timers import phase
from .action_space import action_space
from .assemble import assemble
from .cpfs import lift_cpfs
from .domains import find_domains
from .grounded import ground
from .options import RddlOptions
from .order import order_variables
from .read import read_program
from .reward import reward_and_termination


def compile_rddl(path: str, instance: str | None, options: RddlOptions, timings: dict) -> tuple[Model, list[str]]:
    """Compile an RDDL domain (and instance) file to a :class:`~symbio.compiler.ir.Model`, with notes."""
    notes: list[str] = []
    with phase(timings, "read"):
        program = read_program(path, instance)
    files = (path,) if instance is None else (path, instance)
    for f, reader in zip(files, program.readers):
        notes.append(f"read {f} with {reader}'s parser")
    with phase(timings, "ground"):
        grounded = ground(program, options.max_lifted_outcomes)
    notes.extend(grounded.notes)
    with phase(timings, "cpfs"):
        cpfs = lift_cpfs(grounded, options.persistence)
    notes.extend(cpfs.notes)
    with phase(timings, "domains"):
        domains = find_domains(program, grounded, cpfs, options.max_int_values)
    with phase(timings, "order"):
        order = order_variables(grounded.universe, cpfs)
    with phase(timings, "reward"):
        reward = reward_and_termination(program, grounded, order)
    notes.extend(reward.notes)
    with phase(timings, "actions"):
        actions = action_space(program.instance, grounded.universe, domains, order, options.max_joint_actions)
    model = assemble(program, files, grounded.universe, cpfs, domains, order, reward, actions)
    return model, notes


__all__ = ["compile_rddl"]
