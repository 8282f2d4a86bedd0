"""symbio: probabilistic planning for service robots that can ask people for help.

Domains written in DDC (HYPE's Dynamic Distributional Clauses) or RDDL compile
into one grounded MDP intermediate representation (:mod:`symbio.compiler.ir`),
which exact value iteration (:mod:`symbio.backends.value_iteration`) and a
HYPE-style Monte Carlo planner (:mod:`symbio.backends.hype_mc`) solve.
"""

# First, before any other import: in the `symbio` command, Ctrl-C while the
# modules load prints one line and exits 130 (importing symbio.interrupts
# installs the handler); in any other program it changes nothing.
from . import interrupts as _interrupts  # noqa: F401

__version__ = "0.1.0"

from .errors import (  # noqa: F401  (public re-exports)
    GroundingError,
    Location,
    ModelError,
    ParseError,
    SolverError,
    SymbioError,
)
