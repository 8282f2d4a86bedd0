"""``symbio serve``: the case study's mission through the JSON-lines protocol, bad input, logs, TCP.

Every server is a subprocess talking only to this process (pipes, or TCP on
127.0.0.1); every wait has a timeout and every loop a count.
"""

from __future__ import annotations

import io
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from symbio.compiler.ddc.observations import read_observations
from symbio.compiler.ddc.prolog.terms import to_text
from symbio.runtime.jsonlog import JsonLog
from symbio.runtime.serve import MAX_LINE, Oversized, read_lines

from conftest import DOMAINS, REPO

ROBOT = os.path.join(DOMAINS, "robot.toml")
SCENARIOS = os.path.join(DOMAINS, "ddc", "scenarios")
EXPECTED = json.load(open(os.path.join(SCENARIOS, "expected.json")))["scenarios"]
WANDERING = ["wandering_1.pl", "wandering_2.txt", "wandering_3.txt", "wandering_4.json"]
MISSION = ["mission_kitchen_1.pl", "mission_kitchen_2.txt", "mission_kitchen_3.txt",
           "mission_kitchen_4.json", "mission_kitchen_5.txt"]
SERVE = [sys.executable, "-m", "symbio.cli", "serve", ROBOT]
TIMEOUT = 60.0


def observations(name: str) -> dict:
    """A scenario file as the JSON observation object a robot would send."""
    return {to_text(o.key): to_text(o.value) for o in read_observations(os.path.join(SCENARIOS, name))}


class Served:
    """``symbio serve`` on pipes; a thread drains stdout so neither side blocks the other."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([*SERVE, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, cwd=REPO)
        self.lines: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def send(self, request) -> None:
        data = request if isinstance(request, bytes) else json.dumps(request).encode()
        self.proc.stdin.write(data + b"\n")
        self.proc.stdin.flush()

    def reply(self, timeout: float = TIMEOUT) -> dict:
        line = self.lines.get(timeout=timeout)
        assert line is not None, f"the server ended: {self.stderr()}"
        return json.loads(line)

    def ask(self, request) -> dict:
        self.send(request)
        return self.reply()

    def close(self) -> int:
        self.proc.stdin.close()
        return self.proc.wait(timeout=TIMEOUT)

    def stderr(self) -> str:
        if self.proc.poll() is None:
            return "(still running)"
        return self.proc.stderr.read().decode(errors="replace")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=TIMEOUT)


@pytest.fixture
def served():
    started = []

    def start(*args):
        s = Served(*args)
        started.append(s)
        return s

    yield start
    for s in started:
        s.kill()


# --- (a) the case study's mission ------------------------------------------------------------


def test_mission_of_the_case_study(served):
    """Tables I and III of the seed paper, one observation file after another, through ``serve``.

    The hand-over to the mission needs ``mission = want(robert,coke)`` in the
    wandering state, and no observation gives that: wandering.pl sets
    ``mission`` only as the effect of the confirm action (``mission:t+1 ~
    val(M) := action(respond(_, confirm_mission, M))``) and makes it ``none``
    at every observed step. So after wandering_4's decision
    (respond(robert,confirm_mission,want(robert,coke))), the executor reports
    the confirmed mission as state, as a robot would, and the hand-over fires
    on it; no ``switch`` command is needed.
    """
    s = served()
    for step, name in enumerate(WANDERING):
        reply = s.ask({"observations": observations(name)})
        assert reply["action"] == EXPECTED[name]["paper_action"], (name, reply)
        assert (reply["domain"], reply["step"]) == ("wandering", step)
        assert set(reply["q"]) == set(EXPECTED[name]["q"])
        assert "handover" not in reply
    reply = s.ask({"state": {"mission": "want(robert,coke)"}})
    assert reply["handover"] == ["wandering", "mission"]
    assert (reply["domain"], reply["step"]) == ("mission", 0)
    status = s.ask({"command": "status"})
    assert status["domain"] == "mission" and status["state"]["goal"] == "want(robert,coke)"
    for step, name in enumerate(MISSION, start=1):
        reply = s.ask({"observations": observations(name)})
        assert reply["action"] == EXPECTED[name]["paper_action"], (name, reply)
        assert (reply["domain"], reply["step"]) == ("mission", step)
        for label, q in EXPECTED[name]["q"].items():
            assert abs(reply["q"][label] - q) < 1e-6, (name, label)
    assert s.ask({"command": "reset"}) == {"ok": True, "domain": "wandering", "step": 0}
    assert s.ask({"command": "switch", "domain": "mission"}) == {"ok": True, "domain": "mission", "step": 0}
    assert "error" in s.ask({"command": "switch", "domain": "kitchen"})
    assert s.close() == 0


# --- (b) bad input among good ------------------------------------------------------------------

_BIG = b'{"observations": {"dialog": "' + b"x" * (2 << 20) + b'"}}'
MALFORMED = [
    ("bad JSON", b'{"observations": {"dialog": "idle"'),
    ("not an object", b'["observations"]'),
    ("unknown key", b'{"observatons": {}}'),
    ("unknown observation", json.dumps({"observations": {**observations("wandering_1.pl"),
                                                         "camera_traker(mbot)": "sofa"}}).encode()),
    ("unknown value", b'{"state": {"located(mbot)": "moon"}}'),
    ("unknown variable", b'{"state": {"located(moon)": "sofa"}}'),
    ("wrong type", b'{"observations": {"dialog": ["idle"]}}'),
    ("wrong type", b'{"state": {"located(mbot)": null}}'),
    ("wrong type", b'{"observations": "sofa"}'),
    ("2 MiB line", _BIG),
    ("unknown command", b'{"command": "fly"}'),
    ("bad JSON", b'\xff\xfe not utf-8'),
]


def _good(i: int):
    """A good request: a wandering observation file (expected action) or, one in ten, a state change.

    A state the last root's flat model does not reach costs VI an
    enumeration (20-50 ms here); an observation file seen before is
    compiled and enumerated already (well under a millisecond).
    """
    if i % 10 == 9:
        return {"state": {"located(mbot)": ["bed", "sofa", "kitchen_table"][(i // 10) % 3]}}, None
    name = WANDERING[i % len(WANDERING)]
    return {"observations": observations(name)}, EXPECTED[name]["paper_action"]


@pytest.mark.slow
def test_malformed_requests_get_errors_and_the_server_stays_up(served):
    total, every = 2000, 4
    assert len(_BIG) > 2 * MAX_LINE
    s = served()
    plan = []                          # (request bytes, kind, expected action)
    for i in range(total):
        if i % every == every - 1:
            kind, data = MALFORMED[(i // every) % len(MALFORMED)]
            plan.append((data, kind, None))
        else:
            request, action = _good(i)
            plan.append((json.dumps(request).encode(), "good", action))
    t0 = time.perf_counter()

    def send():
        try:
            for data, _, _ in plan:
                s.send(data)
        except OSError:                # the server ended; the replies say why
            pass

    writer = threading.Thread(target=send, daemon=True)
    writer.start()
    errors = decisions = 0
    decision_s = []
    for i, (data, kind, action) in enumerate(plan):
        reply = s.reply()
        if kind == "good":
            assert "action" in reply and "error" not in reply, (i, reply)
            assert action is None or reply["action"] == action, (i, reply)
            decisions += 1
            decision_s.append(reply["time_s"])
        else:
            assert set(reply) == {"error"} and isinstance(reply["error"], str), (i, kind, reply)
            errors += 1
    elapsed = time.perf_counter() - t0
    writer.join(timeout=TIMEOUT)
    assert s.proc.poll() is None       # still up after all of it
    assert s.ask({"command": "status"})["domain"] == "wandering"
    assert (decisions, errors) == (1500, 500)
    assert elapsed < 60, elapsed
    assert s.close() == 0
    assert "2001 requests, 500 errors" in s.stderr()
    decision_s.sort()
    print(f"\n{total} requests ({errors} malformed) in {elapsed:.2f} s; decisions: median"
          f" {decision_s[len(decision_s) // 2] * 1e3:.2f} ms, max {decision_s[-1] * 1e3:.1f} ms")


def test_error_messages_say_what_is_wrong(served):
    s = served()
    replies = {kind: s.ask(data)["error"] for kind, data in MALFORMED}
    assert replies["bad JSON"].startswith("bad JSON")
    assert "camera_traker(mbot)" in replies["unknown observation"]        # the compiler's message
    assert "grounding error" in replies["unknown observation"]
    assert "moon is not a value of located(mbot)" in replies["unknown value"]
    assert "no state variable located(moon)" in replies["unknown variable"]
    assert "over the limit" in replies["2 MiB line"]
    assert "unknown command 'fly'" in replies["unknown command"]
    assert "'observatons'" in replies["unknown key"]
    assert "error" in s.ask(b"")
    # a failed request changes nothing: the root is still wandering_1's
    before = s.ask({"command": "status"})
    assert "error" in s.ask({"state": {"located(mbot)": "bed", "located(robert)": "moon"}})
    assert s.ask({"command": "status"}) == before
    assert s.close() == 0


# --- (c) the log survives SIGKILL ---------------------------------------------------------------


def test_log_has_whole_lines_after_sigkill(served, tmp_path):
    log = tmp_path / "serve.jsonl"
    s = served("--log", str(log))
    requests = [json.dumps({"observations": observations(WANDERING[i % 4])}).encode() for i in range(4)]

    def send():
        try:
            for i in range(20000):
                s.send(requests[i % 4])
        except (BrokenPipeError, ValueError, OSError):
            pass                       # the server was killed

    threading.Thread(target=send, daemon=True).start()
    for _ in range(300):
        assert "action" in s.reply()
    os.kill(s.proc.pid, signal.SIGKILL)
    s.proc.wait(timeout=TIMEOUT)
    data = log.read_bytes()
    assert data.endswith(b"\n")
    lines = data.decode().splitlines()
    entries = [json.loads(line) for line in lines]
    assert "start" in entries[0] and len(entries) >= 301
    assert all(e["reply"]["action"] for e in entries[1:])
    assert [e["n"] for e in entries[1:]] == list(range(1, len(entries)))


def test_run_log_through_json_log_is_the_text_log(tmp_path):
    from symbio.runtime.robot import read_robot
    from symbio.runtime.run import run_days

    robot = read_robot(ROBOT)
    text = io.StringIO()
    run_days(robot, 1, 0, steps_per_day=12, log=text)
    path = tmp_path / "run.jsonl"
    with JsonLog(str(path), truncate=True) as log:
        run_days(robot, 1, 0, steps_per_day=12, log=log)
    assert path.read_text() == text.getvalue() and text.getvalue().count("\n") == 12


# --- (d) TCP ---------------------------------------------------------------------------------------


def test_tcp_on_an_ephemeral_port(served):
    s = served("--port", "0")
    first = s.reply()
    host, port = first["listening"]["host"], first["listening"]["port"]
    assert host == "127.0.0.1" and port > 0
    with socket.create_connection((host, port), timeout=TIMEOUT) as sock:
        stream = sock.makefile("rwb")

        def ask(data: bytes) -> dict:
            stream.write(data + b"\n")
            stream.flush()
            return json.loads(stream.readline())

        assert ask(json.dumps({"observations": observations("wandering_2.txt")}).encode())["action"] \
            == "navigate(bed)"
        assert "error" in ask(b"not json")
        assert "over the limit" in ask(b"[" * (MAX_LINE + 10))["error"]
        assert ask(b'{"command": "status"}')["step"] == 1
        stream.close()
    with socket.create_connection((host, port), timeout=TIMEOUT) as sock:   # the next client, same session
        stream = sock.makefile("rwb")
        stream.write(b'{"command": "status"}\n')
        stream.flush()
        assert json.loads(stream.readline())["step"] == 1
        stream.close()
    s.proc.send_signal(signal.SIGTERM)
    assert s.proc.wait(timeout=TIMEOUT) == 0
    assert "5 requests, 2 errors" in s.stderr()


# --- the client in docs/ -----------------------------------------------------------------------------


def test_docs_client_runs_as_written():
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    done = subprocess.run([sys.executable, os.path.join(REPO, "docs", "client.py")], capture_output=True,
                          text=True, env=env, cwd=REPO, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["wait", "navigate(bed)"]


# --- reading lines in bounded chunks ---------------------------------------------------------------


def _chunks(data: bytes, size: int):
    stream = io.BytesIO(data)
    return lambda n: stream.read(min(n, size))


@pytest.mark.parametrize("size", [1, 3, 7, 64])
def test_read_lines_holds_at_most_the_limit(size):
    data = b"a\n" + b"x" * 25 + b"\n\nbb\n" + b"y" * 11 + b"\nlast"
    got = list(read_lines(_chunks(data, size), limit=10, chunk=size))
    assert got == [b"a", Oversized(25), b"", b"bb", Oversized(11), b"last"]
    assert list(read_lines(_chunks(b"z" * 30, size), limit=10, chunk=size)) == [Oversized(30)]
    assert list(read_lines(_chunks(b"z" * 10 + b"\n", size), limit=10, chunk=size)) == [b"z" * 10]


# --- in process: odd JSON and symbio's own bugs --------------------------------------------------


def test_odd_json_and_internal_errors_are_error_replies(capsys):
    from symbio.runtime.robot import read_robot
    from symbio.runtime.serve import Server
    from symbio.runtime.session import RobotSession

    server = Server(RobotSession(read_robot(ROBOT)))
    for line in (b"[" * 200_000, b'{"state": {"goal": NaN}}', b'{"seed": 1}', b"{}", b"  ", b"null",
                 b'{"observations": {}, "seed": -1}', b'{"command": "switch"}', b'{"command": "status", "x": 1}'):
        reply = server.reply_to_line(line)
        assert set(reply) == {"error"}, (line[:40], reply)

    def broken(seed=None):
        raise RuntimeError("a bug")

    server.robot.decide = broken
    reply = server.reply_to_line(json.dumps({"observations": observations("wandering_1.pl")}).encode())
    assert reply == {"error": "internal error: RuntimeError: a bug"}
    assert "RuntimeError: a bug" in capsys.readouterr().err          # the traceback, on stderr
    del server.robot.decide
    reply = server.reply_to_line(json.dumps({"observations": observations("wandering_2.txt")}).encode())
    assert reply["action"] == "navigate(bed)"
    assert (server.requests, server.errors) == (11, 10)
