"""Reading Prolog text: a tokenizer and an operator-precedence parser.

DDC domains are Prolog text (ISO term syntax) with extra operators, so this
module reads ISO terms into the located syntax tree of :mod:`.prolog_terms`:

* :func:`read_terms` reads every clause of a file (each a :class:`ReadClause`
  with its location, source text and variable names) and applies the file's
  ``:- op(P, T, Names)`` directives to the rest of the file;
* :func:`read_term` reads one term with an optional final period (used for
  observations);
* :class:`TermReader` reads clause by clause with a live operator table, which
  is what the loader needs to follow ``include`` directives in place;
* :class:`OperatorTable` is the table, :meth:`OperatorTable.ddc` the default
  (ISO, the usual SWI/YAP declaration operators, and DDC's ``:=``, ``<-``,
  ``~``, ``~=``, ``pr`` and ``:`` at 200 xfy so ``h:t+1`` is ``(h:t)+1``).

Every problem is a :class:`~symbio.errors.ParseError` located at the offending
token. Deliberate choices where Prolog systems differ:

* an argument or list element is read at priority 999, so ``f(a :- b)`` needs
  parentheses (ISO; SWI is laxer);
* an infix ``|`` reads as ``;`` (YAP, which HYPE runs on; SWI 7 keeps ``'|'``);
* ``1e10`` is a float as in SWI and YAP (ISO wants ``1.0e10``); ``1.e3`` is not;
* ``0''`` (one quote) is accepted as well as ``0'''`` for the code of ``'``;
* back-quoted text reads as a :class:`~.prolog_terms.String`;
* quoted atoms may span lines; ``\\xHH`` and octal escapes may omit the
  closing backslash.
"""

from __future__ import annotations

import bisect
import gc
import re
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator

from ....errors import Location, ParseError
from .terms import Atom, Number, String, Struct, Term, Var

# ---------------------------------------------------------------------------
# The operator table

PREFIX_TYPES = ("fy", "fx")
INFIX_TYPES = ("xfx", "xfy", "yfx")
POSTFIX_TYPES = ("xf", "yf")
OP_TYPES = PREFIX_TYPES + INFIX_TYPES + POSTFIX_TYPES

_ISO_AND_COMMON = (
    (1200, "xfx", (":-", "-->")),
    (1200, "fx", (":-", "?-")),
    (1150, "fx", ("dynamic", "discontiguous", "initialization", "meta_predicate",
                  "module_transparent", "multifile", "public", "thread_local", "table")),
    (1100, "xfy", (";", "|")),
    (1050, "xfy", ("->", "*->")),
    (1000, "xfy", (",",)),
    (900, "fy", ("\\+",)),
    (600, "xfy", (":",)),
    (700, "xfx", ("=", "\\=", "==", "\\==", "@<", "@>", "@=<", "@>=", "=..", "is",
                  "=:=", "=\\=", "<", ">", "=<", ">=", "=@=", "\\=@=")),
    (500, "yfx", ("+", "-", "/\\", "\\/", "xor")),
    (400, "yfx", ("*", "/", "//", "rem", "mod", "div", "<<", ">>")),
    (200, "xfx", ("**",)),
    (200, "xfy", ("^",)),
    (200, "fy", ("-", "+", "\\")),
    (1, "fx", ("$",)),
)

# DDC's operators (docs: /work/shared/DDC.md, section 1). `:` replaces ISO's 600.
_DDC = (
    (1100, "xfx", (":=", "<-")),
    (1101, "xfx", ("pr",)),
    (690, "xfx", ("~",)),
    (681, "xfx", ("~=",)),
    (200, "xfy", (":",)),
)


class OperatorTable:
    """Prefix, infix and postfix operator definitions, by name.

    Each entry keeps the maximum priorities of the operator's arguments, which
    is all the parser needs: ``prefix[name] = (priority, type, arg_max)``,
    ``infix[name] = (priority, type, left_max, right_max)``,
    ``postfix[name] = (priority, type, left_max)``. The table is mutable (an
    ``op/3`` directive changes it); :meth:`copy` before sharing.

    ``OperatorTable()`` is the DDC default table; ``OperatorTable(())`` is
    empty; ``definitions`` are ``(priority, type, names)`` triples.
    """

    __slots__ = ("prefix", "infix", "postfix")

    def __init__(self, definitions=None):
        if definitions is None:
            definitions = _ISO_AND_COMMON + _DDC
        self.prefix: dict[str, tuple[int, str, int]] = {}
        self.infix: dict[str, tuple[int, str, int, int]] = {}
        self.postfix: dict[str, tuple[int, str, int]] = {}
        for priority, kind, names in definitions:
            for name in names:
                self.add(priority, kind, name)

    @classmethod
    def iso(cls) -> "OperatorTable":
        """The ISO table plus the declaration operators SWI and YAP predefine."""
        return cls(_ISO_AND_COMMON)

    @classmethod
    def ddc(cls) -> "OperatorTable":
        """The default for DDC files: :meth:`iso` with DDC's operators on top."""
        return cls(_ISO_AND_COMMON + _DDC)

    def copy(self) -> "OperatorTable":
        new = OperatorTable(())
        new.prefix = dict(self.prefix)
        new.infix = dict(self.infix)
        new.postfix = dict(self.postfix)
        return new

    def add(self, priority: int, kind: str, name: str) -> None:
        """Define (or, with priority 0, remove) one operator, as ``op/3`` does."""
        if not isinstance(priority, int) or not 0 <= priority <= 1200:
            raise ValueError(f"operator priority must be an integer in 0..1200, not {priority!r}")
        if kind not in OP_TYPES:
            raise ValueError(f"operator type must be one of {', '.join(OP_TYPES)}, not {kind!r}")
        if kind in PREFIX_TYPES:
            table = self.prefix
            entry = (priority, kind, priority if kind == "fy" else priority - 1)
        elif kind in INFIX_TYPES:
            table = self.infix
            left = priority if kind == "yfx" else priority - 1
            right = priority if kind == "xfy" else priority - 1
            entry = (priority, kind, left, right)
        else:
            table = self.postfix
            entry = (priority, kind, priority if kind == "yf" else priority - 1)
        if priority == 0:
            table.pop(name, None)
        else:
            table[name] = entry

    def definitions(self, name: str) -> list[tuple[int, str]]:
        """Every ``(priority, type)`` of ``name``, prefix first."""
        out = []
        for table in (self.prefix, self.infix, self.postfix):
            if name in table:
                out.append(table[name][:2])
        return out

    def is_op(self, name: str) -> bool:
        return name in self.prefix or name in self.infix or name in self.postfix


# ---------------------------------------------------------------------------
# Tokens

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


class _Locator:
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
    locate = _Locator(text, file)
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
                   layout: bool, locate: _Locator) -> tuple:
    """Numbers, quoted text and lexical errors."""
    pos, end = m.span(kind)
    source = m.group(kind)

    def error(message: str, at: int = pos) -> tuple:
        where = (line, col) if at == pos else locate.line_col(at)
        return (ERR, ParseError(message, Location(file, *where)), pos, end, where[0], where[1], layout, False)

    if kind == "int" or kind == "based":
        try:
            value = int(source, 10) if kind == "int" else int(source[2:], _BASES[source[1]])
        except ValueError:   # Python refuses to convert very long decimal literals
            return error(f"integer literal too long ({len(source)} digits)")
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


# ---------------------------------------------------------------------------
# The parser

@dataclass(frozen=True, slots=True)
class ReadClause:
    """One clause as read: its term, where it starts, and its variable names.

    ``variable_names`` lists the named variables in first-occurrence order
    (anonymous ``_`` variables are fresh ``_G<n>`` and are not listed);
    ``singletons`` are the named variables that occur once and do not start
    with ``_``. ``text`` is the clause's source text without the final period.
    """

    term: Term
    loc: Location
    variable_names: tuple[str, ...] = ()
    singletons: tuple[str, ...] = ()
    text: str = field(default="", compare=False, repr=False)


_CLOSERS = frozenset(")]},|")
_TERM_STARTERS = frozenset("([{")
_MAX_PRIORITY = 1200
_ARG_PRIORITY = 999


class _Parser:
    """Operator-precedence parser over a token list; one instance per text.

    ``i`` is the cursor. ERR tokens end the list and are never accepted, so
    every place that rejects a token (:meth:`_unexpected`) raises the lexical
    error instead when the token is one.
    """

    def __init__(self, tokens: list[tuple], text: str, file: str, ops: OperatorTable):
        self.toks = tokens
        self.text = text
        self.file = file
        self.ops = ops
        self.i = 0
        # Generated names for `_` avoid every `_G<n>` the text itself uses.
        self._reserved = {t[VALUE] for t in tokens if t[KIND] == VAR and t[VALUE].startswith("_G")}
        self._anon = 0
        self._var_counts: dict[str, int] = {}

    # -- errors -------------------------------------------------------------

    def _loc(self, tok: tuple) -> Location:
        return Location(self.file, tok[LINE], tok[COL])

    def _error(self, message: str, tok: tuple) -> ParseError:
        if tok[KIND] == ERR:
            return tok[VALUE]
        return ParseError(message, self._loc(tok))

    def _unexpected(self, tok: tuple, expectation: str) -> ParseError:
        """An error at ``tok``: what was expected and what was found."""
        if tok[KIND] == EOF:
            return self._error(f"unexpected end of file: {expectation}", tok)
        message = f"{expectation}, found {describe(tok)}"
        if tok[KIND] == NAME and (tok[VALUE] in self.ops.infix or tok[VALUE] in self.ops.postfix):
            priority = max(p for p, _ in self.ops.definitions(tok[VALUE]))
            message = (f"operator priority clash: `{tok[VALUE]}` ({priority}) cannot stand here "
                       f"({expectation}); put the term it belongs to in parentheses")
        return self._error(message, tok)

    def _operator_expected(self, tok: tuple) -> ParseError:
        """The error for a token after a complete term where an operator or end was due."""
        kind, value = tok[KIND], tok[VALUE]
        if kind == NAME and (value in self.ops.infix or value in self.ops.postfix):
            return self._error(f"operator priority clash at `{value}`: put the operands in parentheses", tok)
        if kind == PUNCT and value in _CLOSERS:
            return self._error(f"unexpected `{value}`: no bracket to close here", tok)
        message = f"operator expected, found {describe(tok)}"
        prev = self.toks[self.i - 1] if self.i else None
        if prev is not None and tok[LINE] > prev[LINE]:
            message += " (missing `.` at the end of the previous clause?)"
        return self._error(message, tok)

    def _expect_close(self, char: str, opener: tuple) -> None:
        tok = self.toks[self.i]
        if tok[KIND] == PUNCT and tok[VALUE] == char:
            self.i += 1
            return
        raise self._unexpected(tok, f"expected `{char}` to close the `{opener[VALUE]}` at "
                                    f"{opener[LINE]}:{opener[COL]}")

    # -- clauses ------------------------------------------------------------

    def at_eof(self) -> bool:
        tok = self.toks[self.i]
        if tok[KIND] == ERR:
            raise tok[VALUE]
        return tok[KIND] == EOF

    def clause(self) -> ReadClause:
        """Read one clause up to and including its end token."""
        first = self.toks[self.i]
        term = self._top(first)
        tok = self.toks[self.i]
        if tok[KIND] != END:
            if tok[KIND] == EOF:
                last = self.toks[self.i - 1]
                line, col = _Locator(self.text, self.file).line_col(last[STOP])
                raise ParseError("missing `.` at the end of the clause", Location(self.file, line, col))
            raise self._operator_expected(tok)
        self.i += 1
        names = tuple(self._var_counts)
        singles = tuple(n for n, c in self._var_counts.items() if c == 1 and not n.startswith("_"))
        return ReadClause(term, self._loc(first), names, singles, self.text[first[START]:tok[START]])

    def single_term(self) -> Term:
        """Read one term, an optional end token, then require the end of the text."""
        first = self.toks[self.i]
        if first[KIND] == EOF:
            raise self._error("expected a term, found nothing", first)
        term = self._top(first)
        tok = self.toks[self.i]
        if tok[KIND] == END:
            self.i += 1
            tok = self.toks[self.i]
        if tok[KIND] != EOF:
            raise self._operator_expected(tok)
        return term

    def _top(self, first: tuple) -> Term:
        self._var_counts = {}
        try:
            return self.parse(_MAX_PRIORITY)
        except RecursionError:
            raise self._error("term nested too deeply to read", first) from None

    # -- terms --------------------------------------------------------------

    def parse(self, max_priority: int) -> Term:
        """A term of priority at most ``max_priority``.

        Right-associative (xfy) chains such as long conjunctions are read in
        a loop with a stack of pending left operands, not by recursion, so the
        length of a body does not meet Python's recursion limit.
        """
        toks = self.toks
        infix = self.ops.infix
        postfix = self.ops.postfix
        pending: list[tuple] = []   # (functor, left operand, enclosing max, priority)
        cur_max = max_priority
        left, left_p = self.primary(cur_max)
        while True:
            tok = toks[self.i]
            kind = tok[KIND]
            entry = None
            if kind == NAME:
                functor = tok[VALUE]
                entry = infix.get(functor)
                if entry is not None and functor in postfix and not self._starts_term(toks[self.i + 1]):
                    entry = None
                if entry is None:
                    post = postfix.get(functor)
                    if post is not None and post[0] <= cur_max and left_p <= post[2]:
                        self.i += 1
                        left, left_p = Struct(functor, (left,), left.loc), post[0]
                        continue
            elif kind == PUNCT and (tok[VALUE] == "," or tok[VALUE] == "|"):
                entry = infix.get(tok[VALUE])
                functor = "," if tok[VALUE] == "," else ";"
            if entry is not None and entry[0] <= cur_max and left_p <= entry[2]:
                self.i += 1
                priority, op_type, _, right_max = entry
                if op_type == "xfy":
                    pending.append((functor, left, cur_max, priority))
                    cur_max = priority
                    left, left_p = self.primary(priority)
                    continue
                right = self.parse(right_max)
                left, left_p = Struct(functor, (left, right), left.loc), priority
                continue
            if not pending:
                return left
            functor, first, cur_max, left_p = pending.pop()
            left = Struct(functor, (first, left), first.loc)

    def primary(self, max_priority: int) -> tuple[Term, int]:
        """An operand: a constant, variable, compound, bracketed or prefix-operator term,
        with its priority."""
        tok = self.toks[self.i]
        kind = tok[KIND]
        if kind == NAME:
            return self._name_term(tok, max_priority)
        if kind == VAR:
            self.i += 1
            name = tok[VALUE]
            if name == "_":
                name = self._fresh()
            else:
                counts = self._var_counts
                counts[name] = counts.get(name, 0) + 1
            return Var(name, Location(self.file, tok[LINE], tok[COL])), 0
        if kind == NUM:
            self.i += 1
            return Number(tok[VALUE], Location(self.file, tok[LINE], tok[COL])), 0
        if kind == STR:
            self.i += 1
            return String(tok[VALUE], self._loc(tok)), 0
        if kind == PUNCT:
            char = tok[VALUE]
            if char == "(":
                self.i += 1
                inner = self.parse(_MAX_PRIORITY)
                self._expect_close(")", tok)
                return inner, 0
            if char == "[":
                return self._list(tok), 0
            if char == "{":
                self.i += 1
                nxt = self.toks[self.i]
                if nxt[KIND] == PUNCT and nxt[VALUE] == "}":
                    self.i += 1
                    return self._empty_brackets("{}", tok), 0
                inner = self.parse(_MAX_PRIORITY)
                self._expect_close("}", tok)
                return Struct("{}", (inner,), self._loc(tok)), 0
        raise self._unexpected(tok, "expected a term")

    def _name_term(self, tok: tuple, max_priority: int) -> tuple[Term, int]:
        name = tok[VALUE]
        nxt = self.toks[self.i + 1]
        if nxt[KIND] == PUNCT and nxt[VALUE] == "(" and not nxt[LAYOUT]:
            self.i += 2
            return self._arguments(tok, nxt), 0
        if name == "-" and nxt[KIND] == NUM and not nxt[LAYOUT] and not tok[QUOTED]:
            self.i += 2
            return Number(-nxt[VALUE], self._loc(tok)), 0
        ops = self.ops
        pre = ops.prefix.get(name)
        if pre is not None and not self._prefix_is_atom(nxt):
            priority, _, arg_max = pre
            if priority > max_priority:
                raise self._error(
                    f"operator priority clash: prefix operator `{name}` ({priority}) where at most "
                    f"{max_priority} is allowed; put it in parentheses", tok)
            self.i += 1
            arg = self.parse(arg_max)
            return Struct(name, (arg,), self._loc(tok)), priority
        if pre is None and not tok[QUOTED] and (name in ops.infix or name in ops.postfix):
            if self._starts_term(nxt) and not (nxt[KIND] == NAME and nxt[VALUE] in ops.infix):
                raise self._error(f"operator `{name}` where a term is expected", tok)
        self.i += 1
        return Atom(name, Location(self.file, tok[LINE], tok[COL])), 0

    def _prefix_is_atom(self, nxt: tuple) -> bool:
        """Whether the prefix operator at the cursor, followed by ``nxt``, stands for itself.

        It does before a closing bracket, a comma, a bar or the end, and before
        an infix or postfix operator that cannot itself start the operand.
        """
        kind = nxt[KIND]
        if kind == END or kind == EOF:
            return True
        if kind == PUNCT:
            return nxt[VALUE] in _CLOSERS or nxt[VALUE] == ","
        if kind == NAME:
            ops = self.ops
            name = nxt[VALUE]
            if name in ops.infix or name in ops.postfix:
                if name in ops.prefix:
                    return False
                after = self.toks[self.i + 2]
                return not (after[KIND] == PUNCT and after[VALUE] == "(" and not after[LAYOUT])
        return False

    @staticmethod
    def _starts_term(tok: tuple) -> bool:
        kind = tok[KIND]
        return kind == NAME or kind == VAR or kind == NUM or kind == STR or (
            kind == PUNCT and tok[VALUE] in _TERM_STARTERS)

    def _arguments(self, functor: tuple, opener: tuple) -> Term:
        toks = self.toks
        args = [self.parse(_ARG_PRIORITY)]
        while True:
            tok = toks[self.i]
            if tok[KIND] == PUNCT:
                if tok[VALUE] == ",":
                    self.i += 1
                    args.append(self.parse(_ARG_PRIORITY))
                    continue
                if tok[VALUE] == ")":
                    self.i += 1
                    return Struct(functor[VALUE], tuple(args), Location(self.file, functor[LINE], functor[COL]))
            raise self._unexpected(
                tok, f"expected `,` or `)` in the arguments of `{functor[VALUE]}` "
                     f"(opened at {opener[LINE]}:{opener[COL]})")

    def _list(self, opener: tuple) -> Term:
        toks = self.toks
        self.i += 1
        tok = toks[self.i]
        if tok[KIND] == PUNCT and tok[VALUE] == "]":
            self.i += 1
            return self._empty_brackets("[]", opener)
        items = [self.parse(_ARG_PRIORITY)]
        tail: Term | None = None
        while True:
            tok = toks[self.i]
            if tok[KIND] == PUNCT and tok[VALUE] == "," and tail is None:
                self.i += 1
                items.append(self.parse(_ARG_PRIORITY))
                continue
            if tok[KIND] == PUNCT and tok[VALUE] == "|" and tail is None:
                self.i += 1
                tail = self.parse(_ARG_PRIORITY)
                continue
            if tok[KIND] == PUNCT and tok[VALUE] == "]":
                self.i += 1
                break
            expected = "`]`" if tail is not None else "`,`, `|` or `]`"
            raise self._unexpected(tok, f"expected {expected} in the list opened at "
                                        f"{opener[LINE]}:{opener[COL]}")
        out = tail if tail is not None else Atom("[]", self._loc(tok))
        for item in reversed(items):
            out = Struct(".", (item, out), item.loc)
        return out

    def _empty_brackets(self, name: str, opener: tuple) -> Term:
        """``[]`` or ``{}``, or the compound ``{}(X)`` / ``[](X)`` when ``(`` follows at once
        (SWI's reading, and how :func:`~.prolog_terms.to_text` writes ``'{}'(X)``)."""
        nxt = self.toks[self.i]
        if nxt[KIND] == PUNCT and nxt[VALUE] == "(" and not nxt[LAYOUT]:
            self.i += 1
            return self._arguments((NAME, name) + opener[2:], nxt)
        return Atom(name, self._loc(opener))

    def _fresh(self) -> str:
        while True:
            self._anon += 1
            name = f"_G{self._anon}"
            if name not in self._reserved:
                return name


@contextmanager
def paused_gc():
    """Pause the cyclic garbage collector: reading makes many small acyclic objects,
    and collections triggered by their allocation cost more than the reading."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


# ---------------------------------------------------------------------------
# Directives the reader itself obeys

def apply_op_directive(goal: Term, ops: OperatorTable) -> bool:
    """Apply every ``op(P, T, Names)`` of a directive's goal (a conjunction) to ``ops``.

    Returns whether the goal held an ``op/3``; raises ParseError (located at
    the ``op`` term) when one is malformed.
    """
    found = False
    for g in _conjunction(goal):
        if not (isinstance(g, Struct) and g.functor == "op" and g.arity == 3):
            continue
        found = True
        priority, kind, names = g.args
        if not isinstance(priority, Number) or not isinstance(priority.value, int):
            raise ParseError("op/3: the priority must be an integer 0..1200", g.loc)
        if not isinstance(kind, Atom):
            raise ParseError("op/3: the type must be an atom such as xfx", g.loc)
        for name in _op_names(names, g):
            if name == "," or name == "|" and priority.value < 1001 and priority.value != 0:
                raise ParseError(f"op/3: `{name}` cannot be given priority {priority.value}", g.loc)
            try:
                ops.add(priority.value, kind.name, name)
            except ValueError as exc:
                raise ParseError(f"op/3: {exc}", g.loc) from None
    return found


def _op_names(names: Term, directive: Struct) -> list[str]:
    if isinstance(names, Atom) and names.name != "[]":
        return [names.name]
    out = []
    t = names
    while isinstance(t, Struct) and t.functor == "." and t.arity == 2:
        if not isinstance(t.args[0], Atom):
            raise ParseError("op/3: operator names must be atoms", directive.loc)
        out.append(t.args[0].name)
        t = t.args[1]
    if not (isinstance(t, Atom) and t.name == "[]"):
        raise ParseError("op/3: the names must be an atom or a list of atoms", directive.loc)
    return out


def _conjunction(t: Term) -> list[Term]:
    out = []
    while isinstance(t, Struct) and t.functor == "," and t.arity == 2:
        out.append(t.args[0])
        t = t.args[1]
    out.append(t)
    return out


def directive_goal(term: Term) -> Term | None:
    """The goal of ``:- G`` or ``?- G``, else None."""
    if isinstance(term, Struct) and term.arity == 1 and term.functor in (":-", "?-"):
        return term.args[0]
    return None


# ---------------------------------------------------------------------------
# Source files

def read_source(path: str) -> str:
    """The UTF-8 text of ``path``; undecodable bytes are a ParseError at their line and column.

    OSError passes through: whether a missing file is the user's command line
    (UsageError) or a directive (ParseError there) is the caller's to say.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start]
        line = before.count(b"\n") + 1
        col = len(before[before.rfind(b"\n") + 1:].decode("utf-8", errors="replace")) + 1
        raise ParseError(f"not UTF-8 text ({exc.reason})", Location(path, line, col)) from None


# ---------------------------------------------------------------------------
# Public entry points

class TermReader:
    """Reads the clauses of one text in order, obeying its ``op/3`` directives.

    ``ops`` is this reader's own table (a copy of the one given); the loader
    may replace it between clauses, e.g. with the table an included file left.
    """

    def __init__(self, text: str, file: str, ops: OperatorTable | None = None):
        if text.startswith("\ufeff"):
            text = " " + text[1:]   # a byte-order mark: blank it, keeping the columns
        self.file = file
        self.ops = (ops or OperatorTable.ddc()).copy()
        with paused_gc():
            self._parser = _Parser(tokenize(text, file), text, file, self.ops)

    def __iter__(self) -> Iterator[ReadClause]:
        return self

    def __next__(self) -> ReadClause:
        parser = self._parser
        parser.ops = self.ops
        if parser.at_eof():
            raise StopIteration
        paused = gc.isenabled()
        if paused:   # as paused_gc(), without a context manager's cost per clause
            gc.disable()
        try:
            clause = parser.clause()
        finally:
            if paused:
                gc.enable()
        goal = directive_goal(clause.term)
        if goal is not None:
            apply_op_directive(goal, self.ops)
        return clause


def read_terms(text: str, file: str, ops: OperatorTable | None = None) -> list[ReadClause]:
    """Every clause of ``text`` (named ``file`` in locations), in order."""
    with paused_gc():
        return list(TermReader(text, file, ops))


def read_term(text: str, file: str, ops: OperatorTable | None = None, start: int = 0,
              stop: int | None = None) -> Term:
    """One term from ``text[start:stop]``, with an optional final period.

    Locations are those in the whole ``text``, so a caller reading a slice of
    a file (an observation value) still reports the file's line and column.
    """
    with paused_gc():
        parser = _Parser(tokenize(text, file, start, stop), text, file, ops or OperatorTable.ddc())
        return parser.single_term()
