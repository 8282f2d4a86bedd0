"""The cyclic garbage collector paused while a model is built.

Compiling a model allocates ~10^5 objects that all live on (the grounded
IR, its tables); each allocation burst triggers the collector, whose full
passes walk every object of the process (numba's, scipy's, jax's when a
benchmark has it loaded) and here find nearly nothing: tens of cyclic
objects per compile of an IPPC instance 10, against 70-80 ms a full pass
with numba and scipy loaded (Navigation 10's compile, 0.15 s without them,
took 0.19-0.30 s with them). The collector runs again as usual after.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager


@contextmanager
def collector_paused():
    """No cyclic collection inside the block (reference counting still frees what it can)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
