"""The RDDL front end.

Phases, in order: ``read`` (pyrddl, pyRDDLGym's parser as fallback, into one
AST: ``ast``), ``ground`` and ``fold`` (grounding, constant folding), ``lift``
(random sub-expressions to CPD outcomes), ``domains`` (finite int domains),
``actions`` and ``bounds`` (joint actions under the preconditions).
``frontend`` runs them.
"""
