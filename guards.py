"""Memory and time budgets for a command: ``--max-memory`` and ``--max-seconds``.

Grounding and enumeration grow with what the input asks for (a
``between(1, 100000, R)`` region, an unbounded predicate, 3,000 observation
lines, an IPPC instance of millions of states), much of it inside clingo or
numpy where no Python loop can look at the clock. So the budget is kept by a
watchdog thread: every :data:`PERIOD` seconds it reads the process's own
resident size (``/proc/self/statm``) and the time since :func:`watch` began.
Past a limit it raises a :class:`~symbio.errors.LimitError` in the main thread
(``PyThreadState_SetAsyncExc``: the next bytecode the main thread runs raises
it, so ``finally`` blocks and ``write_atomic``'s clean-up run), naming the
phase the main thread is in (read from its stack: grounding, enumerating the
reachable states, value iteration, ...) and the function that was growing; if
the main thread is still inside C code :data:`GRACE` seconds later, the
watchdog prints the same error and ends the process (exit 7), removing the
temporary files :mod:`symbio.interrupts` knows of.

The hot loops pay nothing: no check runs in them; the thread sleeps between
samples (a sample is one small read of ``/proc``).

The default memory budget (:func:`default_max_memory`) is the smaller of
4 GiB and 60 % of what the process may still allocate when the command
starts (:func:`symbio.memory.available_bytes`: free memory, the control
group's headroom, the address-space limit); under an address-space limit
(``ulimit -v``, ``prlimit --as``) the virtual size is also kept below 90 % of
it, since that is where allocations start to fail.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import time

from .errors import LimitError, Location
from .memory import available_bytes, format_bytes

PERIOD = 0.25       # seconds between samples (each wake takes the GIL: rarely, or a loaded machine feels it)
GRACE = 0.5         # seconds the main thread has to unwind after the error is raised in it (as for Ctrl-C)
DEFAULT_CAP = 4 << 30
DEFAULT_SHARE = 0.6
AS_SHARE = 0.9

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096

# Where the main thread is, by the module of its innermost symbio frame: (path part, phase).
_PHASES = (
    ("compiler/mdp/flatten", "enumerating the reachable states"),
    ("compiler/mdp/", "evaluating the model"),
    ("compiler/ddc/prolog/", "reading and solving the DDC program"),
    ("compiler/ddc/ground", "grounding the DDC domain"),
    ("compiler/ddc/asp", "grounding the DDC domain (clingo)"),
    ("compiler/ddc/observations", "reading the observations"),
    ("compiler/ddc/", "compiling the DDC domain"),
    ("compiler/rddl/read", "reading the RDDL files"),
    ("compiler/rddl/", "grounding the RDDL instance"),
    ("compiler/ir/", "checking the model"),
    ("backends/value_iteration", "value iteration"),
    ("backends/hype_mc", "HYPE's sampling"),
    ("backends/uct", "UCT's search"),
    ("compiler/", "compiling"),
    ("backends/", "solving"),
)


def default_max_memory() -> int:
    """The smaller of 4 GiB and 60 % of what this process may still allocate (4 GiB when unknown)."""
    free = available_bytes()
    return DEFAULT_CAP if free is None else max(64 << 20, min(DEFAULT_CAP, int(free * DEFAULT_SHARE)))


def parse_size(text: str) -> int:
    """``"2G"``, ``"1.5GiB"``, ``"800M"``, ``"65536"`` (bytes) -> bytes; ``ValueError`` when not a size."""
    t = text.strip().lower().removesuffix("b").removesuffix("i")
    scale = 1
    for suffix, power in (("k", 10), ("m", 20), ("g", 30), ("t", 40)):
        if t.endswith(suffix):
            t, scale = t[:-1], 1 << power
            break
    value = float(t)
    if not (value > 0) or value * scale > 1 << 60:
        raise ValueError(text)
    return int(value * scale)


def _statm() -> tuple[int, int]:
    """(virtual size, resident size) in bytes."""
    with open("/proc/self/statm", "rb") as fh:
        size, resident = fh.read().split()[:2]
    return int(size) * _PAGE, int(resident) * _PAGE


def _address_space_limit() -> int | None:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    return None if soft == resource.RLIM_INFINITY else soft


def where_is(thread_id: int) -> tuple[str, str]:
    """(phase, innermost symbio function) of a thread, from its stack; ("running", "") when unknown."""
    return _phase_of_frame(sys._current_frames().get(thread_id))


def phase_of_traceback(tb) -> tuple[str, str]:
    """(phase, innermost symbio function) where an exception was raised; ("running", "") when unknown."""
    frame = None
    while tb is not None:
        frame, tb = tb.tb_frame, tb.tb_next
    return _phase_of_frame(frame)


def _phase_of_frame(frame) -> tuple[str, str]:
    root = os.path.dirname(os.path.abspath(__file__)) + os.sep
    while frame is not None:
        path = frame.f_code.co_filename
        if path.startswith(root):
            rel = path[len(root):].replace(os.sep, "/")
            if not rel.startswith(("guards", "interrupts", "cli", "files")):
                for part, phase in _PHASES:
                    if rel.startswith(part):
                        module = rel[:-3].replace("/", ".") if rel.endswith(".py") else rel
                        return phase, f"{module}.{frame.f_code.co_name}"
        frame = frame.f_back
    return "running", ""


class _Tripped(LimitError):
    """The error raised in the main thread: instantiated there without arguments, from the watchdog's record."""

    def __init__(self, *args):
        if args:
            super().__init__(*args)
        else:
            err = _ACTIVE.error if _ACTIVE is not None and _ACTIVE.error is not None else LimitError("a budget")
            super().__init__(err.message, err.location, err.notes)


_ACTIVE: "watch | None" = None


class watch:  # noqa: N801 - used as a function: `with watch(...):`
    """Keep the main thread's work within ``max_memory`` bytes resident and ``max_seconds`` of wall time."""

    def __init__(self, max_memory: int | None, max_seconds: float | None = None, where: Location | None = None,
                 memory_flag: str = "--max-memory"):
        self.max_memory = max_memory
        self.max_seconds = max_seconds
        self.where = where
        self.memory_flag = memory_flag
        self.error: LimitError | None = None
        self._stop = threading.Event()
        self._thread = None
        limit = _address_space_limit()
        self.max_virtual = None if limit is None else int(limit * AS_SHARE)

    def __enter__(self):
        global _ACTIVE
        if threading.current_thread() is not threading.main_thread() or not os.path.exists("/proc/self/statm"):
            return self
        if self.max_memory is None and self.max_seconds is None and self.max_virtual is None:
            return self
        self.main = threading.main_thread().ident
        self.start = time.monotonic()
        _ACTIVE = self
        self._thread = threading.Thread(target=self._watch, name="symbio-budget", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        """No more checks (the command is ending); once the error was raised, the watchdog still ends the process."""
        global _ACTIVE
        if self.error is None:
            self._stop.set()
            if _ACTIVE is self:
                _ACTIVE = None

    def _watch(self) -> None:
        while not self._stop.wait(PERIOD):
            try:
                virtual, resident = _statm()
            except (OSError, ValueError):
                return
            elapsed = time.monotonic() - self.start
            message = None
            if self.max_memory is not None and resident > self.max_memory:
                message = (f"{{phase}} took {format_bytes(resident)} of memory, more than {self.memory_flag} "
                           f"of {format_bytes(self.max_memory)}")
            elif self.max_virtual is not None and virtual > self.max_virtual:
                message = (f"{{phase}} reserved {format_bytes(virtual)} of address space, near the "
                           f"{format_bytes(self.max_virtual / AS_SHARE)} limit of this process (ulimit -v)")
            elif self.max_seconds is not None and elapsed > self.max_seconds:
                message = f"{{phase}} ran past --max-seconds {self.max_seconds:g} ({elapsed:.1f} s)"
            if message is not None:
                self._trip(message)
                return

    def _trip(self, message: str) -> None:
        phase, function = where_is(self.main)
        notes = (f"it was growing in {function}",) if function else ()
        if "memory" in message and self.memory_flag != "--max-memory":
            notes += ("the default --max-memory is the smaller of 4 GiB and 60 % of the memory free at the start; "
                      "give --max-memory SIZE to change it",)
        text = message.replace("{phase}", phase[0].upper() + phase[1:])
        self.error = LimitError(text, self.where, notes)
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.main), ctypes.py_object(_Tripped))
        if self._stop.wait(GRACE):
            return  # the main thread is ending on the error
        from . import interrupts

        interrupts.end(LimitError.exit_code, (str(self.error) + "\n").encode("utf-8", "replace"))

    def acknowledge(self) -> None:
        """The main thread has the error and is ending with it: the watchdog need not end the process."""
        self._stop.set()


def active() -> "watch | None":
    return _ACTIVE
