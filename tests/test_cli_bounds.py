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
from symbio.files import MAX_INPUT_BYTES, STALE_AFTER, remove_stale_temps
from symbio.interrupts import GRACE
from symbio.memory import available_bytes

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


def _writer(tmp_path, target: str, signum: int) -> subprocess.CompletedProcess:
    """A process that writes ``target`` and receives ``signum`` while its temporary file exists."""
    script = tmp_path / "writer.py"
    script.write_text(
        "import os, signal, sys\n"
        "from symbio import interrupts\n"
        "from symbio.files import write_atomic\n"
        "def fsync(fd):\n"
        f"    os.kill(os.getpid(), {int(signum)})\n"
        "os.fsync = fsync\n"
        "with interrupts.bounded():\n"
        "    write_atomic(sys.argv[1], 'new text')\n"
    )
    return subprocess.run([sys.executable, str(script), target], capture_output=True, timeout=TIMEOUT, cwd=REPO)


def test_sigterm_while_writing_removes_the_temporary_file_and_exits_143(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old text")
    done = _writer(tmp_path, str(target), signal.SIGTERM)
    assert done.returncode == 143 and done.stderr == b"terminated\n", done
    assert temps(tmp_path) == [] and target.read_text() == "old text"


@pytest.mark.slow
def test_sigterm_during_compile_o_leaves_the_old_file_or_the_new_one_and_no_temporary(ir, tmp_path):
    source = ir(switches(12), "big.json")  # 4,096 states: enumerated in about half a second
    target = tmp_path / "out.json"
    target.write_text("old")
    codes = set()
    for delay in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2):
        code, err, took = _signalled(["-m", "symbio.cli", "compile", source, "-o", str(target)], delay,
                                     signal.SIGTERM, str(tmp_path), may_finish=True)
        codes.add(code)
        assert code in (0, 143) and "Traceback" not in err and took < 1.0, (delay, code, err, took)
        assert code == 0 or err.strip() == "terminated"
        assert temps(tmp_path) == [], delay
        text = target.read_text()
        assert text == "old" or ir_json.loads(text).name == "switches"
    assert 143 in codes


def test_a_temporary_file_left_by_sigkill_is_removed_by_the_next_write(ir, tmp_path):
    target = tmp_path / "out.json"
    done = _writer(tmp_path, str(target), signal.SIGKILL)
    assert done.returncode == -signal.SIGKILL
    (left,) = temps(tmp_path)
    assert left.startswith(".symbio-out.json.")  # named after its target, with its writer's pid
    young = run("compile", ir(corridor()), "-o", str(target))
    assert young.returncode == 0 and temps(tmp_path) == [left]  # written a moment ago: maybe still being written
    old = time.time() - STALE_AFTER - 5
    os.utime(tmp_path / left, (old, old))
    again = run("compile", ir(corridor()), "-o", str(target))
    assert again.returncode == 0 and temps(tmp_path) == []
    assert ir_json.loads(target.read_text()) == corridor()


def test_a_living_writers_temporary_file_stays(tmp_path):
    live = tmp_path / f".symbio-out.json.{os.getpid()}.0123abcd.tmp"      # this process: alive
    other = tmp_path / ".symbio-other.json.999999999.0123abcd.tmp"         # another target's
    legacy_young = tmp_path / ".symbio-a1b2c3d4.tmp"                        # an older symbio's, recent
    for p in (live, other, legacy_young):
        p.write_text("partial")
        os.utime(p, (time.time() - 600, time.time() - 600))
    assert remove_stale_temps(str(tmp_path), "out.json") == []
    os.utime(legacy_young, (time.time() - 7200, time.time() - 7200))
    assert remove_stale_temps(str(tmp_path), "out.json") == [str(legacy_young)]
    assert temps(tmp_path) == sorted([live.name, other.name])


# --- -o: what it may replace, and when the disk says no ----------------------------------------------


def test_output_must_be_a_regular_file(runner, ir, tmp_path):
    model = ir(corridor())
    real = tmp_path / "real.json"
    real.write_text("keep")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for target, kind in ((link, "a symbolic link"), (fifo, "a FIFO"), ("/proc/self/fd/1", "a symbolic link")):
        res = runner.invoke(cli, ["compile", model, "-o", str(target)])
        assert res.exit_code == 2 and f"cannot write {target}: it is {kind}" in res.stderr, res.stderr
    assert link.is_symlink() and real.read_text() == "keep" and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    res = runner.invoke(cli, ["compile", model, "-o", str(tmp_path)])
    assert res.exit_code == 2 and "is a directory" in res.stderr
    res = runner.invoke(cli, ["compile", model, "-o", ""])
    assert res.exit_code == 2 and "-o needs a file name" in res.stderr
    assert temps(tmp_path) == []


def test_full_disk_is_a_limit_error_naming_the_path(runner, ir, tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = tmp_path / "out.json"
    target.write_text("old")
    monkeypatch.setattr(os, "fsync", full)
    res = runner.invoke(cli, ["compile", ir(corridor()), "-o", str(target)])
    assert res.exit_code == 7 and f"cannot write {target}: No space left on device" in res.stderr, res.stderr
    assert target.read_text() == "old" and temps(tmp_path) == []


def test_file_size_limit_is_a_limit_error(ir, tmp_path):
    target = tmp_path / "out.json"

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200, 200))  # Python ignores SIGXFSZ: writes fail with EFBIG

    done = run("compile", ir(corridor()), "-o", str(target), preexec_fn=small_files)
    assert done.returncode == 7 and f"cannot write {target}: File too large" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not target.exists() and temps(tmp_path) == []


@pytest.fixture
def tiny_tmpfs(tmp_path):
    """A full 64 KiB tmpfs (root only; skipped elsewhere)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                      capture_output=True, timeout=TIMEOUT).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        with open(mnt / "filler", "wb", buffering=0) as fh:
            try:
                while True:
                    fh.write(b"x" * 4096)
                    fh.flush()
            except OSError:
                pass
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True, timeout=TIMEOUT)


def test_a_really_full_disk(ir, tiny_tmpfs):
    target = tiny_tmpfs / "out.json"
    done = run("compile", ir(corridor()), "-o", str(target))
    assert done.returncode == 7 and f"cannot write {target}: No space left on device" in done.stderr, done.stderr
    assert not target.exists() and temps(tiny_tmpfs) == []


def _can_create(directory) -> bool:
    try:
        (directory / "probe").write_text("")
    except OSError:
        return False
    (directory / "probe").unlink()
    return True


@pytest.fixture
def read_only_dir(tmp_path):
    """A directory nothing can be created in: mode 0555, or immutable (chattr +i) for root; else skipped."""
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "out.json").write_text("old")
    ro.chmod(0o555)
    if not _can_create(ro):
        try:
            yield ro
        finally:
            ro.chmod(0o755)
        return
    ro.chmod(0o755)  # root ignores the mode: make it immutable instead
    if not shutil.which("chattr") or subprocess.run(["chattr", "+i", str(ro)], capture_output=True,
                                                    timeout=TIMEOUT).returncode != 0:
        pytest.skip("root ignores a directory's mode and chattr +i is not available here")
    try:
        if _can_create(ro):
            pytest.skip("chattr +i does not stop root here")
        yield ro
    finally:
        subprocess.run(["chattr", "-i", str(ro)], capture_output=True, timeout=TIMEOUT)


def test_read_only_target_is_a_usage_error_naming_the_path(ir, read_only_dir):
    target = read_only_dir / "out.json"
    done = run("compile", ir(corridor()), "-o", str(target))
    assert done.returncode == 2 and f"cannot write {target}: " in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and target.read_text() == "old" and temps(read_only_dir) == []


# --- flags --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("args,code,message", [
    (["solve", "{m}", "--seed", "-1"], 2, "--seed must be at least 0 (got -1)"),
    (["simulate", "{m}", "--seed", "-1"], 2, "--seed must be at least 0 (got -1)"),
    (["solve", "{m}", "--max-states", "-1"], 2, "--max-states must be at least 1 (got -1)"),
    (["solve", "{m}", "--max-states", "0"], 2, "--max-states must be at least 1 (got 0)"),
    (["compile", "{m}", "--max-states", "0"], 2, "compile --no-enumerate skips enumerating"),
    (["compare", "{m}", "--max-states", "-5"], 2, "--max-states must be at least 1 (got -5)"),
    (["simulate", "{m}", "--episodes", "0"], 2, "--episodes must be at least 1 (got 0)"),
    (["simulate", "{m}", "--episodes", str(10**12)], 7, f"--episodes {10**12}: the episodes' returns would take"),
    (["simulate", "{m}", "--horizon", "0"], 2, "--horizon must be at least 1 (got 0)"),
])
def test_flags_out_of_range(runner, ir, args, code, message):
    res = runner.invoke(cli, [a.format(m=ir(corridor())) for a in args])
    assert res.exit_code == code and message in res.stderr, res.stderr


@pytest.mark.parametrize("command", ["solve", "compare", "simulate"])
def test_a_horizon_whose_policy_table_cannot_fit_is_refused_up_front(runner, command):
    horizon = 10**9  # 96 states x 2 bytes x 10**9 steps: 179 GiB
    free = available_bytes()
    if free is not None and free > 96 * 2 * horizon:
        pytest.skip("this machine has room for a 179 GiB table")
    args = [command, *WANDERING, "--horizon", str(horizon)] + (["--policy", "vi"] if command == "simulate" else [])
    started = time.monotonic()
    res = runner.invoke(cli, args)
    assert res.exit_code == 7, res.stderr
    assert "a horizon of 1000000000 steps over 96 states: the policy table would take 178.8 GiB" in res.stderr
    assert "give a smaller --horizon" in res.stderr and time.monotonic() - started < 30


def test_compile_past_max_states_exits_7_with_the_summary(runner, ir, tmp_path):
    model = ir(corridor())
    target = tmp_path / "out.json"
    res = runner.invoke(cli, ["compile", model, "--max-states", "1", "--json", "-o", str(target)])
    assert res.exit_code == 7 and "limit exceeded: more than 1 reachable states" in res.stderr
    summary = json.loads(res.stdout)
    assert summary["reachable_states"] is None and "more than 1 reachable states" in summary["note"]
    assert ir_json.loads(target.read_text()) == corridor()  # the IR does not depend on the enumeration
    res = runner.invoke(cli, ["compile", model, "--max-states", "1"])
    assert res.exit_code == 7 and "not enumerated" in res.stdout and "more than 1 reachable states" in res.stderr
    for skip in ("--no-enumerate", "--check"):
        res = runner.invoke(cli, ["compile", model, "--max-states", "1", skip, "--json"])
        assert res.exit_code == 0 and json.loads(res.stdout)["reachable_states"] is None


# --- input files ----------------------------------------------------------------------------------------


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return str(path)


@pytest.mark.parametrize("where", ["model", "model.json", "observations", "rddl instance", "robot"])
@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/dev/urandom"])
def test_an_input_that_is_not_a_regular_file_is_refused_at_once(where, special, fifo, tmp_path):
    path = fifo if special == "fifo" else special
    if where == "model.json":  # by its extension, the IR's reader: no sniffing of its head first
        os.symlink(path, tmp_path / "m.json")
        path = str(tmp_path / "m.json")
    args = {
        "model": ["compile", path],
        "model.json": ["compile", path],
        "observations": ["compile", WANDERING[0], "--observations", path],
        "rddl instance": ["compile", os.path.join(DOMAINS, "rddl", "wandering.rddl"), path],
        "robot": ["run", path],
    }[where]
    started = time.monotonic()
    done = run(*args, timeout=30)
    kind = "a FIFO" if special == "fifo" else "a character device"
    assert done.returncode == 2, done.stderr
    assert f"cannot read {path}: it is {kind}, not a regular file" in done.stderr, done.stderr
    assert time.monotonic() - started < 30


def test_an_input_over_the_size_cap_is_a_limit_error(tmp_path):
    big = tmp_path / "big.pl"
    with open(big, "wb") as fh:
        fh.truncate(MAX_INPUT_BYTES + 1)  # sparse: nothing is written
    obs = tmp_path / "obs.txt"
    with open(obs, "wb") as fh:
        fh.truncate(MAX_INPUT_BYTES + 1)
    for args, path in ((["compile", str(big)], big), (["compile", WANDERING[0], "--observations", str(obs)], obs)):
        done = run(*args)
        assert done.returncode == 7, done.stderr
        assert f"{path}: limit exceeded: the file is larger than the 64 MiB an input file may have" in done.stderr


def test_an_include_that_is_not_a_regular_file_is_an_error_at_the_directive(tmp_path):
    os.mkfifo(tmp_path / "world.pl")
    main = tmp_path / "main.pl"
    main.write_text(":- include('world.pl').\n")
    done = run("compile", str(main), timeout=30)
    assert done.returncode == 3 and f"{main}:1:4: parse error: include" in done.stderr, done.stderr


def test_sigint_inside_llvmlites_callback_ends_the_process_at_once(monkeypatch):
    """A KeyboardInterrupt raised in llvmlite's Python code, which numba's compiler calls back into from C,
    would be printed as an ignored exception with its traceback while the command went on (CI met it once,
    0.6 s into a HYPE solve); there the handler ends the process (exit 130, one line) instead."""
    import types

    from symbio import interrupts

    ended = []
    monkeypatch.setattr(interrupts, "end", lambda code, line=None: ended.append((code, line)))
    monkeypatch.setattr(interrupts, "_interrupted", False)
    code = types.SimpleNamespace(co_filename=os.path.join("site-packages", "llvmlite", "binding", "executionengine.py"))
    with pytest.raises(KeyboardInterrupt):  # (end is stubbed: the real one does not return)
        interrupts._interrupt(signal.SIGINT, types.SimpleNamespace(f_code=code))
    assert ended == [(130, b"interrupted\n")]
    ended.clear()
    monkeypatch.setattr(interrupts, "_interrupted", False)
    elsewhere = types.SimpleNamespace(f_code=types.SimpleNamespace(co_filename=interrupts.__file__))
    with pytest.raises(KeyboardInterrupt):
        interrupts._interrupt(signal.SIGINT, elsewhere)
    assert ended == []
