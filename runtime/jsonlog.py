"""JSON-lines logs that a crash cannot leave half-written.

Each entry is encoded first and then handed to the kernel in one
``os.write`` on a descriptor opened with ``O_APPEND``: a process killed
between two entries (even by SIGKILL, which no handler sees) leaves only
whole lines behind, and nothing sits in a user-space buffer waiting for a
flush. ``symbio run --log`` and ``symbio serve --log`` write through it.
"""

from __future__ import annotations

import json
import os

from ..errors import UsageError


def encode(entry) -> bytes:
    """One log line: compact JSON (no NaN or infinity: not JSON), newline-terminated."""
    return (json.dumps(entry, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")


class JsonLog:
    """An append-only JSON-lines file; ``truncate`` empties it first (a new run's log)."""

    def __init__(self, path: str, truncate: bool = False):
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | getattr(os, "O_CLOEXEC", 0)
        if truncate:
            flags |= os.O_TRUNC
        try:
            self._fd = os.open(path, flags, 0o666)
        except OSError as exc:
            raise UsageError(f"cannot write {path}: {exc.strerror}") from None
        self.path = path

    def write(self, entry) -> None:
        """Append ``entry`` as one line, with a single write of the whole line."""
        data = encode(entry)
        written = os.write(self._fd, data)
        # A regular file takes the whole line at once; only a full disk or a
        # resource limit writes less, and then the rest follows straight on.
        while written < len(data):
            data = data[written:]
            written = os.write(self._fd, data)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> "JsonLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class TextJsonLog:
    """The same lines on a text file object (a StringIO in tests), flushed after each."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, entry) -> None:
        self.stream.write(encode(entry).decode("utf-8"))
        self.stream.flush()

    def close(self) -> None:  # the stream belongs to the caller
        pass


def as_json_log(log) -> JsonLog | TextJsonLog | None:
    """``log`` as something with ``write(entry)``: a JsonLog as it is, a text stream wrapped, None as None."""
    if log is None or isinstance(log, (JsonLog, TextJsonLog)):
        return log
    return TextJsonLog(log)
