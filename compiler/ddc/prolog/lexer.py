"""Tokenizing Prolog text: ISO tokens, with locations, for the reader.

:func:`tokenize` turns a text (or a slice of one) into a list of plain-tuple
tokens (fields :data:`KIND`, :data:`VALUE`, ... below) ending in EOF tokens; a
lexical error becomes an ERR token, so the reader reports problems in text
order. Deliberate choices where Prolog systems differ:

* ``1e10`` is a float as in SWI and YAP (ISO wants ``1.0e10``); ``1.e3`` is not;
* ``0''`` (one quote) is accepted as well as ``0'''`` for the code of ``'``;
* back-quoted text reads as a :class:`~.terms.String`;
* quoted atoms may span lines; ``\\xHH`` and octal escapes may omit the
  closing backslash.
"""

from __future__ import annotations

import bisect
import math
import re

from ....errors import Location, ParseError
from ...ir.values import MAX_INT_DIGITS, allow_int_digits

# One pattern for every token, each match optionally preceded by blanks (group
# `ws`). Alternatives are ordered by frequency where order does not matter; it
# matters for: comments before graphic tokens, `end` before graphic tokens,
# floats and `0'c` before integers, the `bad*` catch-alls last.
_TOKEN_RE = re.compile(
    r"""
    (?P<ws>[ \t\r\n]*)
    (?:(?P<name>[a-z][A-Za-z0-9_]*)
    |(?P<punct>[()\[\]{},|])
    |(?P<var>[A-Z_][A-Za-z0-9_]*)
    |(?P<layout>\s+)
    |(?P<comment>%[^\n]*)
    |(?P<block>/\*.*?\*/)
    |(?P<badblock>/\*)
    |(?P<end>\.(?=\s|%|\Z))
    |(?P<graphic>[\#$&*+\-./:<=>?@^~\\]+)
    |(?P<float>\d+\.\d+(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)
    |(?P<based>0(?:x[0-9a-fA-F]+|o[0-7]+|b[01]+))
    |(?P<char>0'(?:\\(?:x[0-9a-fA-F]*\\?|[0-7]+\\?|.)|''|[^\n]))
    |(?P<badchar>0')
    |(?P<int>\d+)
    |(?P<quoted>'(?:[^'\\]|''|\\(?:x[0-9a-fA-F]*\\|[0-7]+\\|.))*')
    |(?P<string>"(?:[^"\\]|""|\\(?:x[0-9a-fA-F]*\\|[0-7]+\\|.))*")
    |(?P<backq>`(?:[^`\\]|``|\\(?:x[0-9a-fA-F]*\\|[0-7]+\\|.))*`)
    |(?P<solo>[!;])
    |(?P<badquote>['"`])
    |(?P<bad>.))
    """,
    re.VERBOSE | re.DOTALL,
)

_GROUP_NAMES = [None] * (_TOKEN_RE.groups + 1)
for _name, _index in _TOKEN_RE.groupindex.items():
    _GROUP_NAMES[_index] = _name

_ESCAPE_RE = re.compile(r"\\(?:x([0-9a-fA-F]*)\\?|([0-7]+)\\?|(.))", re.DOTALL)
_SIMPLE_ESCAPES = {
    "a": "\a", "b": "\b", "f": "\f", "n": "\n", "r": "\r", "t": "\t", "v": "\v",
    "e": "\x1b", "s": " ", "\\": "\\", "'": "'", '"': '"', "`": "`",
    "\n": "",  # a backslash before a line end continues the text on the next line
}

# Token kinds.
NAME, VAR, NUM, STR, PUNCT, END, EOF, ERR = "name", "var", "number", "string", "punct", "end", "eof", "error"

# A token is a plain tuple (the reader makes hundreds of thousands of them):
# (kind, value, start, stop, line, col, layout_before, quoted). ``value`` is the
# ParseError of an ERR token; ``layout_before`` is true after layout, a comment
# or at the start of the text (what tells ``f(`` from ``f (``).
KIND, VALUE, START, STOP, LINE, COL, LAYOUT, QUOTED = range(8)

_SKIP = frozenset(("layout", "comment", "block"))
_MULTILINE = frozenset(("layout", "block", "quoted", "string", "backq"))
_SIMPLE_KINDS = {"name": NAME, "graphic": NAME, "solo": NAME, "var": VAR, "punct": PUNCT, "end": END}
_BASES = {"x": 16, "o": 8, "b": 2}


def describe(tok: tuple) -> str:
    """A token as an error message names it."""
    kind, value = tok[KIND], tok[VALUE]
    if kind == END:
        return "end of clause `.`"
    if kind == EOF:
        return "end of file"
    if kind == VAR:
        return f"variable `{value}`"
    if kind == NUM:
        return f"number `{value}`"
    if kind == STR:
        return "a string"
    if kind == NAME and tok[QUOTED]:
        return f"atom '{value}'"
    return f"`{value}`"


class Locator:
    """Maps character offsets to 1-based (line, column) in one text (for the rare cases
    where a position inside a token, or after one, is needed)."""

    def __init__(self, text: str, file: str):
        self.file = file
        self.text = text
        self._starts: list[int] | None = None

    def line_col(self, pos: int) -> tuple[int, int]:
        if self._starts is None:
            self._starts = [0] + [m.end() for m in re.finditer("\n", self.text)]
        i = bisect.bisect_right(self._starts, pos) - 1
        return i + 1, pos - self._starts[i] + 1

    def at(self, pos: int) -> Location:
        return Location(self.file, *self.line_col(pos))


def tokenize(text: str, file: str, start: int = 0, stop: int | None = None) -> list[tuple]:
    """The tokens of ``text[start:stop]``, ending with EOF tokens.

    Locations are those in the whole ``text``. A lexical error does not raise
    here: it becomes an ERR token (its value the ParseError) and ends the
    list, so the parser reports errors in text order.
    """
    if stop is None:
        stop = len(text)
    locate = Locator(text, file)
    tokens: list[tuple] = []
    append = tokens.append
    line, col = locate.line_col(start)
    line_start = start - col + 1
    layout = True
    simple = _SIMPLE_KINDS
    names = _GROUP_NAMES
    for m in _TOKEN_RE.finditer(text, start, stop):
        group = m.lastindex
        kind = names[group]
        pos, end = m.span(group)
        blank = m.start()
        if blank < pos:
            layout = True
            newlines = text.count("\n", blank, pos)
            if newlines:
                line += newlines
                line_start = text.rfind("\n", blank, pos) + 1
        if kind in _SKIP:
            layout = True
        else:
            col = pos - line_start + 1
            if kind in simple:
                append((simple[kind], text[pos:end], pos, end, line, col, layout, False))
            else:
                tok = _special_token(kind, m, text, file, line, col, layout, locate)
                append(tok)
                if tok[KIND] == ERR:
                    break
            layout = False
        if kind in _MULTILINE:
            newlines = text.count("\n", pos, end)
            if newlines:
                line += newlines
                line_start = text.rfind("\n", pos, end) + 1
    else:
        line, col = locate.line_col(stop)
    eof = (EOF, None, stop, stop, line, col, True, False)
    tokens.extend((eof, eof, eof))   # lookahead past the end sees EOF
    return tokens


def _special_token(kind: str, m: re.Match, text: str, file: str, line: int, col: int,
                   layout: bool, locate: Locator) -> tuple:
    """Numbers, quoted text and lexical errors."""
    pos, end = m.span(kind)
    source = m.group(kind)

    def error(message: str, at: int = pos) -> tuple:
        where = (line, col) if at == pos else locate.line_col(at)
        return (ERR, ParseError(message, Location(file, *where)), pos, end, where[0], where[1], layout, False)

    if kind == "int" or kind == "based":
        # the decimal digits of the value (a based literal's, at most one too many)
        digits = len(source) if kind == "int" else int(len(source[2:]) * math.log10(_BASES[source[1]])) + 1
        if not allow_int_digits(digits):
            return error(f"integer literal too long ({digits} digits; symbio reads up to {MAX_INT_DIGITS})")
        value = int(source, 10) if kind == "int" else int(source[2:], _BASES[source[1]])
        return (NUM, value, pos, end, line, col, layout, False)
    if kind == "float":
        value = float(source)
        if value == float("inf"):
            return error(f"float literal {source} is out of range")
        return (NUM, value, pos, end, line, col, layout, False)
    if kind in ("quoted", "string", "backq"):
        quote = source[0]
        value = _unquote(source[1:-1], quote)
        if isinstance(value, tuple):   # a bad escape: its offset inside the quotes, its text
            offset, escape = value
            return error(f"bad escape sequence `{escape}`", pos + 1 + offset)
        if kind == "quoted":
            return (NAME, value, pos, end, line, col, layout, True)
        return (STR, value, pos, end, line, col, layout, False)
    if kind == "char":
        body = source[2:]
        if body.startswith("\\"):
            decoded = _escape(_ESCAPE_RE.match(body))
            if not decoded:   # also the line continuation, which has no code
                return error(f"bad escape sequence `{body[:4]}` in a character code", pos + 2)
            return (NUM, ord(decoded), pos, end, line, col, layout, False)
        return (NUM, ord(body[0]), pos, end, line, col, layout, False)
    if kind == "badchar":
        return error("missing character after `0'`")
    if kind == "badquote":
        what = {"'": "quoted atom", '"': "string", "`": "back-quoted text"}[source]
        return error(f"unterminated {what}: the {source} here is never closed")
    if kind == "badblock":
        return error("unterminated block comment: `/*` without `*/`")
    return error(f"unexpected character {source!r}")


def _unquote(body: str, quote: str) -> str | tuple[int, str]:
    """The value of quoted text (between the quotes), or (offset, text) of a bad escape."""
    if "\\" not in body:
        return body.replace(quote + quote, quote)
    out = []
    pos = 0
    for m in _ESCAPE_RE.finditer(body):
        decoded = _escape(m)
        if decoded is None:
            return m.start(), m.group()
        out.append(body[pos:m.start()].replace(quote + quote, quote))
        out.append(decoded)
        pos = m.end()
    out.append(body[pos:].replace(quote + quote, quote))
    return "".join(out)


def _escape(m: re.Match | None) -> str | None:
    if m is None:
        return None
    hexa, octal, other = m.groups()
    try:
        if hexa is not None:
            return chr(int(hexa, 16)) if hexa else None
        if octal is not None:
            return chr(int(octal, 8))
    except (ValueError, OverflowError):
        return None
    return _SIMPLE_ESCAPES.get(other)
