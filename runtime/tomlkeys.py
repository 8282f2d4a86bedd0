"""Where the keys of a TOML text are: tomllib gives values without positions, errors need them.

:class:`KeyLocator` scans the text (which tomllib has already read, so the
scan can be lenient) into key path -> :class:`~symbio.errors.Location`, so
that a robot file's mistake is reported at the key it is about.
"""

from __future__ import annotations

import re

from ..errors import Location

_TOKEN = re.compile(r'''(?P<nl>\n)|(?P<ws>[ \t\r]+)|(?P<comment>\#[^\n]*)
    |(?P<mstr>"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\')|(?P<str>"(?:[^"\\\n]|\\.)*"|'[^'\n]*')
    |(?P<punct>[\[\]{}=,.])|(?P<bare>[^\s\[\]{}=,\#"'.]+)|(?P<other>.)''', re.X | re.S)


class KeyLocator:
    """Where each key of a TOML text is: key path -> Location (tomllib's values keep no positions).

    A key path is a tuple of keys, with an array's index after its key:
    ``("domains", "wandering", "model")``, ``("handover", 1, "when", "mission")``.
    The text has already been read by tomllib, so this scan can be lenient.
    """

    def __init__(self, path: str, text: str):
        self.path = path
        self.keys: dict[tuple, Location] = {}
        starts = [0] + [m.end() for m in re.finditer(r"\n", text)]
        self._tokens = []
        for m in _TOKEN.finditer(text):
            if m.lastgroup in ("ws", "comment"):
                continue
            line = _bisect(starts, m.start())
            self._tokens.append((m.lastgroup, m.group(), Location(path, line + 1, m.start() - starts[line] + 1)))
        self._i = 0
        self._scan()

    def of(self, *path) -> Location:
        """The location of ``path``, or of its longest prefix the text has (the file's start if none)."""
        for n in range(len(path), 0, -1):
            if path[:n] in self.keys:
                return self.keys[path[:n]]
        return Location(self.path, 1, 1)

    # --- the scan -----------------------------------------------------------------

    def _peek(self):
        return self._tokens[self._i] if self._i < len(self._tokens) else ("end", "", None)

    def _next(self):
        tok = self._peek()
        self._i += 1
        return tok

    def _scan(self) -> None:
        table, arrays = (), {}
        while self._i < len(self._tokens):
            kind, text, _ = self._peek()
            if kind == "nl":
                self._next()
            elif text == "[":
                self._next()
                double = self._peek()[1] == "[" and self._adjacent()
                if double:
                    self._next()
                keys = self._dotted()
                path = ()
                for k, (key, loc) in enumerate(keys):
                    path += (key,)
                    if double and k == len(keys) - 1:
                        arrays[path] = arrays.get(path, 0) + 1
                    if path in arrays:
                        path += (arrays[path] - 1,)
                    self.keys.setdefault(path, loc)
                table = path
                self._skip_line()
            elif kind in ("bare", "str"):
                self._keyval(table)
            else:
                self._skip_line()

    def _dotted(self) -> list[tuple[str, Location]]:
        keys = []
        while True:
            kind, text, loc = self._next()
            if kind == "str":
                text = text[1:-1]
            elif kind != "bare":
                return keys
            keys.append((text, loc))
            if self._peek()[1] != ".":
                return keys
            self._next()

    def _keyval(self, prefix: tuple) -> None:
        path = prefix
        for key, loc in self._dotted_before_equals():
            path += (key,)
            self.keys.setdefault(path, loc)
        self._value(path)

    def _dotted_before_equals(self):
        keys = self._dotted()
        if self._peek()[1] == "=":
            self._next()
        return keys

    def _value(self, path: tuple) -> None:
        kind, text, _ = self._next()
        if text == "{":
            while self._peek()[1] not in ("}", "") and self._peek()[0] != "end":
                if self._peek()[1] == ",":
                    self._next()
                elif self._peek()[0] in ("bare", "str"):
                    self._keyval(path)
                else:
                    self._next()
            self._next()
        elif text == "[":
            index = 0
            while self._peek()[0] != "end" and self._peek()[1] != "]":
                if self._peek()[1] == "," or self._peek()[0] == "nl":
                    self._next()
                    continue
                self._value(path + (index,))
                index += 1
            self._next()
        else:  # a scalar; floats and dates read as several tokens
            while self._peek()[0] not in ("nl", "end") and self._peek()[1] not in (",", "}", "]"):
                self._next()

    def _adjacent(self) -> bool:
        """Whether the next token starts right after the previous one (``[[`` of a header)."""
        before, after = self._tokens[self._i - 1][2], self._tokens[self._i][2]
        return before.line == after.line and after.col == before.col + 1

    def _skip_line(self) -> None:
        while self._peek()[0] not in ("nl", "end"):
            self._next()


def _bisect(starts: list[int], offset: int) -> int:
    lo, hi = 0, len(starts)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if starts[mid] <= offset:
            lo = mid
        else:
            hi = mid
    return lo
