"""The RDDL front end's options (each one a ``symbio compile`` flag)."""

from __future__ import annotations

from dataclasses import dataclass

from ...options import option

# 2018's domains leave max-nondef-actions unbounded and constrain with
# preconditions; 16,384 admits 294 of the 320 IPPC instances (the others name
# their joint action space in the error).
DEFAULT_MAX_JOINT_ACTIONS = 16384


@dataclass(frozen=True)
class RddlOptions:
    """What the RDDL front end may be asked; the defaults keep RDDL's meaning."""

    persistence: bool = option(
        False, "let a state fluent without a cpf keep its value (a generated frame axiom)")
    max_joint_actions: int = option(
        DEFAULT_MAX_JOINT_ACTIONS, "stop when more joint actions than this satisfy the preconditions", minimum=1)
    max_lifted_outcomes: int = option(
        4096, "stop when the random sub-expressions of one cpf have more joint outcomes than this", minimum=1)
    max_int_values: int = option(
        10_000, "stop when an integer fluent can take more values than this", minimum=1)
