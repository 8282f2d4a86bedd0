"""``symbio serve``: a robot's planner as a service, JSON lines in and out.

A real robot's executor holds one :class:`~.session.RobotSession` open and
talks to it one JSON object per line, one reply per request, over
stdin/stdout or (``--port N``) TCP on 127.0.0.1. Requests::

    {"observations": {"camera_tracker(mbot)": "sofa", ...}}   DDC: what the robot observed
    {"state": {"located(mbot)": "sofa", ...}}                 any language: the named state
                                                              variables; the others keep their values
    {"observations": {...}, "state": {...}}                   both: observations, then the state
                                                              (say ``mission`` confirmed)
    (any of those may add "seed": N for a sampling backend)

make the next root, then the hand-overs of the current domain are checked
and the current domain decides; the reply is::

    {"action": "wait", "q": {"wait": -10.86, ...}, "domain": "wandering", "step": 0,
     "time_s": 0.0002, "handover": ["wandering", "mission"]}      (handover: when one happened)

After the reply the domain's step counter advances: the robot acts, and its
next request brings what it then observed. Commands::

    {"command": "reset"}                       every domain back to its start, the start domain current
    {"command": "switch", "domain": "mission"} start that domain (sharing the variables it has)
    {"command": "status"}                      the domain, step, state text, language and domains

reply ``{"ok": true, "domain": ..., "step": ...}`` (status: its fields).
Anything else gets ``{"error": "reason"}`` and the session carries on as
before the request (a request that fails changes nothing): bad JSON, not an
object, unknown keys, commands or domains, an observation no rule reads (the
compiler's message), a value not in the variable's domain, a wrong type, a
line over :data:`MAX_LINE` bytes (read in bounded chunks; the rest of the
line is discarded unread into memory). A bug in symbio while answering is
an error reply too, with its traceback on stderr. End of input ends the
server (exit 0); over TCP, a client's end of input ends its connection and
SIGTERM or SIGINT ends the server.

Over TCP, clients are served one at a time, in the order they connect, and
share the one session: a second executor waits until the first disconnects.
With ``--log FILE`` every request is one line of FILE (``{"t", "n",
"request", "reply"}``), appended through :class:`~.jsonlog.JsonLog`.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socketserver
import sys
import time
import traceback
from dataclasses import dataclass
from typing import Callable, Iterator, Mapping

from ..compiler.ir.model import UNDEF
from ..compiler.ir.values import Value, format_value, is_numeric
from ..errors import SymbioError
from .jsonlog import JsonLog, encode
from .robot import RobotSpec
from .session import DomainSession, RobotSession

MAX_LINE = 1 << 20          # bytes of one request line (1 MiB)
CHUNK = 1 << 16             # bytes read at a time
_LISTED = 12                # names listed in an error message, at most


# --- reading lines -----------------------------------------------------------------------


@dataclass(frozen=True)
class Oversized:
    """A line longer than the limit, discarded; ``size`` its length in bytes."""

    size: int


def read_lines(read: Callable[[int], bytes], limit: int = MAX_LINE,
               chunk: int = CHUNK) -> Iterator[bytes | Oversized]:
    """The lines (without their newline) that ``read`` gives, holding at most ``limit`` bytes of one.

    A longer line is skipped to its newline as it arrives and comes out as
    :class:`Oversized`; a last line without a newline still counts.
    """
    buf = bytearray()
    dropped = -1                              # >= 0: inside an oversized line, bytes so far
    while True:
        data = read(chunk)
        if not data:
            if dropped >= 0:
                yield Oversized(dropped)
            elif buf:
                yield bytes(buf)
            return
        start = 0
        while (newline := data.find(b"\n", start)) >= 0:
            piece = data[start:newline]
            if dropped >= 0:
                yield Oversized(dropped + len(piece))
            elif len(buf) + len(piece) > limit:
                yield Oversized(len(buf) + len(piece))
            else:
                buf += piece
                yield bytes(buf)
            buf.clear()
            dropped = -1
            start = newline + 1
        rest = len(data) - start
        if dropped >= 0:
            dropped += rest
        elif len(buf) + rest > limit:
            dropped = len(buf) + rest
            buf.clear()
        else:
            buf += data[start:]


# --- the protocol --------------------------------------------------------------------------


class RequestError(Exception):
    """A request the server cannot take; its message is the reply's ``error``."""


_DECISION_KEYS = ("observations", "state", "seed")
_COMMANDS = {"reset": {"command"}, "status": {"command"}, "switch": {"command", "domain"}}


class Server:
    """The protocol over one robot session: a line in, a reply out."""

    def __init__(self, session: RobotSession, log: JsonLog | None = None):
        self.robot = session
        self.log = log
        self.requests = 0
        self.errors = 0
        self._log_failed = False

    def reply_to_line(self, line: bytes | Oversized) -> dict:
        """The reply to one line of input (never raises)."""
        self.requests += 1
        request = None
        try:
            request = parse_request(line)
            reply = self.handle(request)
        except RequestError as err:
            reply = {"error": str(err)}
        except Exception as exc:  # a bug in symbio: answer, say so on stderr, carry on
            traceback.print_exc(file=sys.stderr)
            reply = {"error": f"internal error: {type(exc).__name__}: {exc}"}
        if "error" in reply:
            self.errors += 1
        self._log(line, request, reply)
        return reply

    def handle(self, request: dict) -> dict:
        """The reply to a parsed request; RequestError if it cannot be taken."""
        if "command" in request:
            return self._command(request)
        extra = sorted(set(request) - set(_DECISION_KEYS))
        if extra:
            raise RequestError(f"unknown key {extra[0]!r} (a request has observations and/or state, and"
                               " optionally seed; or a command)")
        if "observations" not in request and "state" not in request:
            raise RequestError("a request needs observations, state or command")
        seed = request.get("seed")
        if seed is not None and (type(seed) is not int or not 0 <= seed < 2**63):
            raise RequestError("'seed' must be an integer from 0 to 2**63-1")
        s = self.robot.session
        before = (s.model, s.state)
        try:
            if "observations" in request:
                observe(s, request["observations"])
            if "state" in request:
                set_named(s, request["state"])
        except BaseException:
            s.model, s.state = before         # a failed request changes nothing
            raise
        passed = _symbio(self.robot.handover)
        step = _symbio(self.robot.decide, seed)
        reply = {"action": step.action, "q": {a: _finite(q) for a, q in step.q.items()},
                 "domain": step.domain, "step": step.step, "time_s": step.time_s}
        if passed is not None:
            reply["handover"] = list(passed)
        self.robot.session.step += 1          # the robot acts on the reply
        return reply

    def _command(self, request: dict) -> dict:
        command = request["command"]
        if not isinstance(command, str) or command not in _COMMANDS:
            raise RequestError(f"unknown command {command!r} (commands: {', '.join(_COMMANDS)})")
        extra = sorted(set(request) - _COMMANDS[command])
        if extra:
            raise RequestError(f"unknown key {extra[0]!r} in the {command} command")
        robot = self.robot
        if command == "reset":
            robot.reset()
        elif command == "switch":
            target = request.get("domain")
            if not isinstance(target, str):
                raise RequestError(f"switch needs \"domain\": one of {', '.join(robot.domains)}")
            _symbio(robot.switch, target)
        else:
            s = robot.session
            return {"domain": robot.current, "step": s.step, "language": s.model.language,
                    "state": s.text(), "domains": list(robot.domains)}
        return {"ok": True, "domain": robot.current, "step": robot.session.step}

    def _log(self, line, request, reply) -> None:
        if self.log is None:
            return
        if request is None:   # not a JSON object: keep the start of what came
            request = ({"oversized": line.size} if isinstance(line, Oversized)
                       else {"raw": line[:200].decode("utf-8", "replace")})
        entry = {"t": round(time.time(), 6), "n": self.requests, "request": request, "reply": reply}
        try:
            self.log.write(entry)
        except (OSError, ValueError, RecursionError) as exc:
            if not self._log_failed:      # the robot matters more than its log: warn once, carry on
                print(f"symbio serve: cannot write the log {self.log.path}: {exc}", file=sys.stderr)
                self._log_failed = True


def parse_request(line: bytes | Oversized) -> dict:
    """The JSON object on ``line``; RequestError if it is not one."""
    if isinstance(line, Oversized):
        raise RequestError(f"the line is {line.size} bytes, over the limit of {MAX_LINE}; discarded")
    if not line.strip():
        raise RequestError("an empty line (send one JSON object per line)")
    try:
        request = json.loads(line, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:   # UnicodeDecodeError is a ValueError
        raise RequestError(f"bad JSON: {exc}") from None
    if not isinstance(request, dict):
        raise RequestError(f"a request is a JSON object, not {_json_kind(request)}")
    return request


def observe(s: DomainSession, observations) -> None:
    """Make the JSON observation object the next root of ``s`` (DDC)."""
    if not isinstance(observations, dict) or not observations:
        raise RequestError("'observations' must be a non-empty object of \"key\": \"value\"")
    for key, value in observations.items():
        if value is None or not isinstance(value, (str, int, float)):
            raise RequestError(f"observation {key}: the value must be a string, number or boolean,"
                               f" not {_json_kind(value)}")
    _symbio(s.observe, json.dumps(observations))


def set_named(s: DomainSession, table) -> None:
    """Set the state variables ``table`` names (variable text -> value text); the others keep theirs."""
    if not isinstance(table, dict) or not table:
        raise RequestError("'state' must be a non-empty object of \"variable\": \"value\"")
    model = s.model
    style = "rddl" if model.language == "rddl" else "prolog"
    index = s.names
    values = s.named()
    for name_text, value_text in table.items():
        name = s.find(name_text)
        if name is None:
            listed = _list(format_value(v.name, style) for v in model.state_vars)
            raise RequestError(f"{s.spec.name} has no state variable {name_text} (state variables: {listed})")
        var = model.state_vars[index[name]]
        values[name] = _value(var, name_text, value_text, style)
    _symbio(s.set_state, values)


def _value(var, name_text: str, text, style: str) -> Value:
    """The value of ``var``'s domain written ``text`` (JSON numbers and booleans as their text)."""
    if isinstance(text, bool):
        text = "true" if text else "false"
    elif isinstance(text, (int, float)):
        text = repr(text)
    elif not isinstance(text, str):
        raise RequestError(f"state {name_text}: the value must be a string, not {_json_kind(text)}")
    written = {format_value(x, style): x for x in var.domain}
    if text in written:
        return written[text]
    loose = [x for t, x in written.items() if t.replace(" ", "") == text.replace(" ", "")]
    if len(loose) == 1:
        return loose[0]
    try:
        number = float(text)
    except ValueError:
        number = None
    if number is not None:
        for x in var.domain:
            if is_numeric(x) and not isinstance(x, bool) and x == number:
                return x
    if text == "undefined":
        return UNDEF
    raise RequestError(f"{text} is not a value of {name_text} (values: {_list(written)})")


# --- helpers -----------------------------------------------------------------------------------


def _symbio(fn, *args):
    """``fn(*args)``, a SymbioError (the user's mistake, with its place) as a RequestError."""
    try:
        return fn(*args)
    except SymbioError as err:
        raise RequestError(str(err)) from None


def _no_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def _finite(q: float):
    return q if isinstance(q, float) and math.isfinite(q) or type(q) is int else None


def _json_kind(value) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "an array", dict: "an object"}.get(type(value), type(value).__name__)


def _list(names) -> str:
    names = list(names)
    more = f", ... ({len(names)} in all)" if len(names) > _LISTED else ""
    return ", ".join(names[:_LISTED]) + more


# --- transports ----------------------------------------------------------------------------------


def serve_stream(server: Server, read: Callable[[int], bytes], write: Callable[[bytes], object],
                 flush: Callable[[], object] = lambda: None) -> None:
    """Answer every line ``read`` gives until its end, each reply written (and flushed) at once."""
    for line in read_lines(read):
        write(encode(server.reply_to_line(line)))
        flush()


def serve_stdio(server: Server) -> None:
    """Requests on stdin, replies on stdout, until stdin ends (or stdout's reader goes away)."""
    out = sys.stdout.buffer
    try:
        serve_stream(server, sys.stdin.buffer.read1, out.write, out.flush)
    except BrokenPipeError:
        # the reader went away: stop, and let the interpreter's last flush find /dev/null
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


class _Handler(socketserver.StreamRequestHandler):
    def handle(self) -> None:
        try:
            serve_stream(self.server.protocol, self.rfile.read1, self.wfile.write)
        except OSError:          # the client reset or closed the connection mid-line
            pass


class _TcpServer(socketserver.TCPServer):
    allow_reuse_address = True

    def __init__(self, port: int, protocol: Server):
        super().__init__(("127.0.0.1", port), _Handler)
        self.protocol = protocol


def serve_tcp(server: Server, port: int) -> None:
    """Serve clients on 127.0.0.1:``port`` (0: any free port) one at a time until SIGTERM or SIGINT.

    The first line on stdout is ``{"listening": {"host": "127.0.0.1", "port": N}}``.
    """
    with _TcpServer(port, server) as tcp:
        host, bound = tcp.server_address[:2]
        sys.stdout.write(json.dumps({"listening": {"host": host, "port": bound}}) + "\n")
        sys.stdout.flush()
        print(f"symbio serve: JSON lines on {host}:{bound}", file=sys.stderr, flush=True)
        previous = signal.signal(signal.SIGTERM, _exit_quietly)
        try:
            tcp.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            signal.signal(signal.SIGTERM, previous)


def _exit_quietly(signum, frame):
    raise KeyboardInterrupt


def serve(robot: RobotSpec, port: int | None = None, log_path: str | None = None) -> Server:
    """Compile the robot's domains and serve them (stdin/stdout, or TCP with ``port``)."""
    t0 = time.perf_counter()
    session = RobotSession(robot)
    log = JsonLog(log_path) if log_path else None
    server = Server(session, log)
    try:
        if log is not None:
            log.write({"t": round(time.time(), 6), "start": robot.path, "domains": list(session.domains)})
        print(f"symbio serve: {', '.join(session.domains)} compiled in {time.perf_counter() - t0:.2f} s",
              file=sys.stderr, flush=True)
        if port is None:
            serve_stdio(server)
        else:
            serve_tcp(server, port)
    finally:
        if log is not None:
            log.close()
    print(f"symbio serve: {server.requests} requests, {server.errors} errors", file=sys.stderr)
    return server
