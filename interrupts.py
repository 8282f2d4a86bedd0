"""Ctrl-C and SIGTERM on the command line: one line, exit 130 or 143, no temporary file left.

A command meets a signal in one of three moments:

* **starting** (:func:`guard`, from the first line of ``symbio``'s
  own import until a command's body runs: click, numpy, the backends and
  the argument parsing take about 0.3 s). A ``KeyboardInterrupt`` raised
  inside an import would reach the console script's top level as a
  traceback, and there is nothing to clean up yet, so SIGINT prints
  ``interrupted`` and ends the process at once (SIGTERM: ``terminated``, 143).
* **working** (:func:`bounded`, around the body of ``compile``, ``solve``,
  ``compare``, ``simulate``). SIGINT raises ``KeyboardInterrupt`` in the main
  thread, so ``finally`` blocks run and the CLI prints ``interrupted``; a
  watchdog thread, woken through :func:`signal.set_wakeup_fd` (written by
  the C-level handler even while the main thread is inside numpy or clingo),
  ends the process :data:`GRACE` seconds later if it has not ended by then.
  A second SIGINT ends it at once. SIGTERM and SIGHUP end it at once.
* **ended**: whoever ends the process first removes the temporary files
  registered with :func:`temp_file` (``write_atomic``'s), prints the one
  line and calls ``os._exit``.

Only the ``symbio`` command installs any of this (:func:`started_as_command`):
importing the package from a program or a test changes no signal handler
until a command runs under :func:`bounded`, which restores them afterwards.
"""

from __future__ import annotations

import _thread
import os
import signal
import sys

GRACE = 0.5  # seconds from SIGINT to the watchdog's exit, if the main thread has not returned by then

_LINES = {signal.SIGINT: b"interrupted\n", signal.SIGTERM: b"terminated\n", signal.SIGHUP: b"hung up\n"}

_DEFAULTS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}  # Python's own

_temp_files: set[str] = set()
_end_lock = _thread.RLock()  # re-entrant: a second signal may arrive while the main thread is ending
_reported = False
_interrupted = False         # a SIGINT reached a command's body (the next one ends the process at once)


def started_as_command() -> bool:
    """Whether this process is the ``symbio`` command (the console script, or ``python -m symbio[.cli]``)."""
    if sys.argv and os.path.basename(sys.argv[0]) in ("symbio", "symbio.exe", "symbio-script.py"):
        return True
    argv = list(getattr(sys, "orig_argv", ()))  # the interpreter's own command line (Python >= 3.10)
    i = 1
    while i < len(argv):
        arg = argv[i]
        if arg == "-m":
            return argv[i + 1:i + 2] in (["symbio.cli"], ["symbio"])
        if arg == "-c" or not arg.startswith("-"):
            return False  # -c code or a script runs, not symbio
        i += 2 if arg in ("-X", "-W") else 1  # the options that take a separate argument
    return False


def guard() -> None:
    """In the ``symbio`` command: from now on SIGINT (SIGTERM) prints one line and exits 130 (143) at once.

    Importing this module calls it (the package imports it first thing),
    :func:`symbio.cli.handles_errors` once a command's body is done (the
    interpreter's shutdown). A no-op in any other program, and for a signal
    that is ignored (``nohup``, a background job) or already has a handler.
    """
    if not started_as_command():
        return
    for signum, default in _DEFAULTS.items():
        if signal.getsignal(signum) == default:
            try:
                signal.signal(signum, _end_on_signal)
            except ValueError:  # not the main thread
                return


def unguard() -> None:
    """A command's body starts: SIGINT raises ``KeyboardInterrupt`` again, SIGTERM kills (``run``, ``serve``)."""
    for signum, default in _DEFAULTS.items():
        if signal.getsignal(signum) is _end_on_signal:
            signal.signal(signum, default)


def report(line: bytes, echo=None) -> None:
    """Print ``line`` on stderr (with ``echo(text)`` when given) unless the process's one line is printed."""
    with _end_lock:
        _report(line, echo)


def _report(line: bytes, echo=None) -> None:
    global _reported
    if _reported:
        return
    _reported = True
    try:
        if echo is not None:
            echo(line.decode().rstrip("\n"))
        else:
            os.write(2, line)
    except OSError:
        pass


def end(code: int, line: bytes | None = None) -> None:
    """End the process now: remove the registered temporary files, print ``line`` once, ``os._exit(code)``.

    Another thread holding the lock for long (printing into a full pipe)
    delays this by at most 0.2 s; the line is then left out.
    """
    locked = _end_lock.acquire(timeout=0.2)
    try:
        for path in list(_temp_files):
            try:
                os.unlink(path)
            except OSError:
                pass
        if line and locked:
            _report(line)
    finally:
        os._exit(code)


def _end_on_signal(signum, frame):
    end(128 + signum, _LINES.get(signum))


def _interrupt(signum, frame):
    global _interrupted
    if _interrupted or _in_callback(frame):
        # a second Ctrl-C (the first one's unwinding is taking too long), or one that lands in llvmlite's
        # Python code, which numba's compiler calls back into from C: an exception raised there is "ignored"
        # with a traceback on stderr and the command goes on, so the process ends at once instead
        end(130, _LINES[signum])
    _interrupted = True
    raise KeyboardInterrupt


def _in_callback(frame) -> bool:
    """Whether the interrupted code is llvmlite's (its object-cache notifications are ctypes callbacks)."""
    return frame is not None and f"{os.sep}llvmlite{os.sep}" in frame.f_code.co_filename


class temp_file:  # noqa: N801 - used as a function: `with temp_file(path):`
    """Register ``path`` (about to be created) for removal if a signal ends the process."""

    def __init__(self, path: str):
        self.path = path

    def __enter__(self) -> str:
        _temp_files.add(self.path)
        return self.path

    def __exit__(self, *exc) -> None:
        _temp_files.discard(self.path)


class bounded:  # noqa: N801 - used as a function: `with bounded():`
    """Around a command's body: SIGINT unwinds, a watchdog makes sure the process ends within a second.

    The handlers it replaces come back on exit (signals someone chose to
    ignore, as ``nohup`` does, stay ignored throughout).
    """

    def __enter__(self):
        import threading

        global _interrupted
        self.previous = {}
        self.dog = None
        if threading.current_thread() is not threading.main_thread():  # handlers belong to the main thread
            return self
        _interrupted = False
        for signum, handler in ((signal.SIGINT, _interrupt), (signal.SIGTERM, _end_on_signal),
                                (signal.SIGHUP, _end_on_signal)):
            old = signal.getsignal(signum)
            if old == signal.SIG_IGN:
                continue
            self.previous[signum] = old
            signal.signal(signum, handler)
        self.dog = _Watchdog(tuple(self.previous))
        return self

    def __exit__(self, *exc) -> None:
        if self.dog is not None:
            self.dog.stop()
        for signum, old in self.previous.items():
            signal.signal(signum, old if old is not None else signal.SIG_DFL)


class _Watchdog:
    """Ends the process when the main thread cannot: it is woken by the C-level signal handler."""

    def __init__(self, signums: tuple[int, ...]):
        import threading

        self.signums = signums
        self.r, self.w = os.pipe()
        os.set_blocking(self.w, False)  # set_wakeup_fd requires it: a full pipe must not block the handler
        self.previous_fd = signal.set_wakeup_fd(self.w, warn_on_full_buffer=False)
        self.deadline = None
        threading.Thread(target=self._watch, name="symbio-interrupts", daemon=True).start()

    def _watch(self):
        import time

        try:
            while True:
                data = os.read(self.r, 64)
                if not data:
                    return  # stop() closed the pipe
                for signum in data:
                    if signum not in self.signums:
                        continue
                    if signum != signal.SIGINT:
                        end(128 + signum, _LINES.get(signum))
                    self.deadline = time.monotonic() + GRACE
                    time.sleep(GRACE)
                    end(130, _LINES[signum])
        finally:
            os.close(self.r)

    def stop(self):
        if self.deadline is not None or _interrupted:
            return  # interrupted: the watchdog stays to make sure the process ends
        signal.set_wakeup_fd(self.previous_fd)
        os.close(self.w)  # the watchdog reads end-of-file and returns


# Guarded as soon as this module has run, before the import machinery's own
# bookkeeping (where a KeyboardInterrupt would still be a traceback).
guard()
