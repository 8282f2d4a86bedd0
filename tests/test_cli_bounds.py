"""Bounded on any input, the command line's part (issue 14): interrupts, outputs, flags, input files.

* Ctrl-C at any moment of ``compile``, ``solve``, ``compare``, ``simulate``
  (the imports included) prints one line and exits 130 within a second;
  SIGTERM removes ``-o``'s temporary file and exits 143; a temporary file a
  SIGKILL left is removed by the next write to the same output.
* ``-o`` replaces only a regular file; a full disk, a file size limit or a
  read-only target is a clean error naming the path.
* Flags that would make an allocation too large, or make no sense, are
  refused up front (exit 7, exit 2), naming the flag.
* An input that is not a regular file (a FIFO, ``/dev/zero``) is refused
  before it is opened for reading; an input over 64 MiB is exit 7.

Processes are subprocesses with timeouts (a FIFO that hangs or a signal
that is not delivered fails the test rather than the run). The signal tests
synchronise on ``-X importtime``'s line for ``symbio.interrupts``, the first
module of symbio to load, so a delay of 0 s lands in symbio's own imports
and not in the interpreter's start (which no Python package can guard).
"""

from __future__ import annotations

import errno
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time

import pytest

from symbio.cli import cli
from symbio.compiler.ir import json_form as ir_json
from symbio.compiler.ir.expr import TRUE, Const, Layer, Ref, eq
from symbio.compiler.ir.model import (CPD, Action, Categorical, Default, DefaultKind, InitialState, Model, Outcome,
                                      Reward, RewardMode, RewardTerm, Rule, Variable, VarType)
from symbio.interrupts import GRACE

from conftest import DOMAINS, REPO
from models import corridor

SYMBIO = [sys.executable, "-m", "symbio.cli"]
SCRIPT = os.path.join(os.path.dirname(sys.executable), "symbio")  # the console script, where installed
TIMEOUT = 60.0
WANDERING = [os.path.join(DOMAINS, "ddc", "wandering.pl"),
             "--observations", os.path.join(DOMAINS, "ddc", "scenarios", "wandering_2.txt")]  # 96 states


def run(*args, timeout=TIMEOUT, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([*SYMBIO, *args], capture_output=True, text=True, timeout=timeout, cwd=REPO, **kwargs)


def switches(k: int) -> Model:
    """k switches, an action turns one on: 2**k reachable states, enumerated for seconds when k is 18."""
    xs = tuple(Variable(f"x{i}", ("off", "on"), VarType.ENUM) for i in range(k))
    act = Variable("action", tuple(f"flip{i}" for i in range(k)), VarType.ENUM)
    a = Ref(Layer.ACTION, 0)
    cpds = tuple(CPD((Rule(eq(a, f"flip{i}"), Categorical((Outcome(Const(1.0), Const("on")),))),),
                     Default(DefaultKind.PERSIST, generated=True)) for i in range(k))
    return Model(name="switches", language="ir", state_vars=xs, action_vars=(act,),
                 actions=tuple(Action(f"flip{i}", (i,), TRUE) for i in range(k)), next_cpds=cpds,
                 reward=Reward(RewardMode.FIRST_MATCH, (RewardTerm(TRUE, Const(1.0)),)),
                 initial=(InitialState(1.0, tuple("off" for _ in xs)),), discount=1.0, horizon=3)


@pytest.fixture
def ir(tmp_path):
    """Write an IR model to a file; its path."""

    def write(model: Model, name: str = "model.json") -> str:
        path = tmp_path / name
        path.write_text(ir_json.dumps(model))
        return str(path)

    return write


def temps(directory) -> list[str]:
    return sorted(p for p in os.listdir(directory) if p.startswith(".symbio-"))


# --- interrupts ------------------------------------------------------------------------------------


def _signalled(argv: list[str], delay: float, signum: int, cwd: str, may_finish: bool = False):
    """Start ``argv`` under ``-X importtime``, send ``signum`` ``delay`` s after symbio's first module ran.

    Returns the exit code, stderr without the import-time lines, and the seconds from the signal to the
    exit (0 when ``may_finish`` and it finished first).
    """
    proc = subprocess.Popen([sys.executable, "-X", "importtime", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, cwd=cwd)
    loaded = threading.Event()
    lines: list[bytes] = []

    def drain():  # a full pipe would stall the child: read all of it, all the time
        for line in proc.stderr:
            if lines and lines[-1].rstrip().endswith(b" symbio.interrupts"):
                loaded.set()  # the next import after it: the guard is installed
            lines.append(line)
        loaded.set()

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        assert loaded.wait(TIMEOUT), "symbio did not start"
        time.sleep(delay)
        if proc.poll() is not None and may_finish:
            took = 0.0
        else:
            assert proc.poll() is None, f"the command ended before the signal (exit {proc.returncode})"
            sent = time.monotonic()
            proc.send_signal(signum)
            proc.wait(TIMEOUT)
            took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(TIMEOUT)
    text = b"".join(x for x in lines if not x.startswith(b"import time:")).decode(errors="replace")
    return proc.returncode, text, took


DELAYS = (0.0, 0.05, 0.15, 0.3, 0.6, 1.0)  # after symbio's first import: its imports (~0.3 s), parsing, the body


def _long_running(command: str, ir) -> list[str]:
    """Each command on an input it takes seconds over."""
    if command == "compile":
        return ["compile", ir(switches(18)), "--json"]
    if command == "solve":
        return ["solve", ir(corridor()), "--backend", "hype", "--episodes", str(10**9)]
    if command == "compare":
        return ["compare", ir(corridor()), "--seeds", str(10**9)]
    return ["simulate", ir(corridor()), "--episodes", str(10**8)]  # 1,526 batches of 65,536 episodes


@pytest.mark.slow
@pytest.mark.parametrize("command", ["compile", "solve", "compare", "simulate"])
def test_sigint_at_any_moment_is_one_line_and_exit_130_within_a_second(command, ir, tmp_path):
    argv = ["-m", "symbio.cli", *_long_running(command, ir)]
    took = {}
    for delay in DELAYS:
        code, err, took[delay] = _signalled(argv, delay, signal.SIGINT, str(tmp_path))
        assert code == 130, (delay, code, err)
        assert "Traceback" not in err and err.strip() == "interrupted", (delay, err)
    assert max(took.values()) < 1.0, took


@pytest.mark.slow
def test_sigint_through_the_console_script(ir, tmp_path):
    if not os.path.exists(SCRIPT):
        pytest.skip("no console script next to the interpreter")
    argv = [SCRIPT, *_long_running("simulate", ir)]
    for delay in (0.0, 0.1, 0.4):
        code, err, took = _signalled(argv, delay, signal.SIGINT, str(tmp_path))
        assert (code, err.strip()) == (130, "interrupted") and took < 1.0, (delay, code, err, took)


def test_sigint_while_the_main_thread_is_in_c_code_ends_within_a_second(tmp_path):
    """The watchdog: PBKDF2 runs in C without the GIL and never returns to Python in time (as clingo may)."""
    script = tmp_path / "busy.py"
    script.write_text(
        "import hashlib\n"
        "from symbio import interrupts\n"
        "print('ready', flush=True)\n"
        "with interrupts.bounded():\n"
        "    hashlib.pbkdf2_hmac('sha256', b'password', b'salt', 10**9)  # minutes in one C call\n"
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    try:
        assert proc.stdout.readline() == b"ready\n"
        time.sleep(0.2)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=TIMEOUT)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and err == b"interrupted\n", (proc.returncode, err)
    assert GRACE <= took < 1.0, took
