"""Reading Prolog text: an operator-precedence parser over :mod:`.lexer`'s tokens.

DDC domains are Prolog text (ISO term syntax) with extra operators, so this
module reads ISO terms into the located syntax tree of :mod:`.terms`:

* :func:`read_terms` reads every clause of a file (each a :class:`ReadClause`
  with its location, source text and variable names) and applies the file's
  ``:- op(P, T, Names)`` directives to the rest of the file;
* :func:`read_term` reads one term with an optional final period (used for
  observations);
* :class:`TermReader` reads clause by clause with a live operator table, which
  is what the loader needs to follow ``include`` directives in place.

The operator table is :class:`~.operators.OperatorTable`. Every problem is a
:class:`~symbio.errors.ParseError` located at the offending token. Deliberate
choices where Prolog systems differ (lexical ones are listed in :mod:`.lexer`):

* an argument or list element is read at priority 999, so ``f(a :- b)`` needs
  parentheses (ISO; SWI is laxer);
* an infix ``|`` reads as ``;`` (YAP, which HYPE runs on; SWI 7 keeps ``'|'``).
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator

from ....errors import Location, ParseError
from ....files import read_input
from .lexer import (
    COL, END, EOF, ERR, KIND, LAYOUT, LINE, NAME, NUM, PUNCT, QUOTED, START, STOP, STR, VALUE, VAR, Locator, describe, tokenize,
)
from .operators import OperatorTable, apply_op_directive
from .terms import Atom, Number, String, Struct, Term, Var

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


MAX_DEPTH = 2000
"""How deep a term read from a file may nest (list elements and chained operators count).

The compiler walks terms recursively (unification, renaming, printing, the
ASP translation); a bound here, checked once per clause, turns a 100,000-long
body into a parse error at the clause rather than Python's recursion limit
somewhere later. The CLI raises the interpreter's recursion limit well above
what this depth needs (:mod:`symbio.cli`)."""


def too_deep(term: Term, limit: int = MAX_DEPTH) -> Term | None:
    """The first compound found deeper than ``limit`` in ``term`` (iteratively), or ``None``."""
    stack = [(term, 1)]
    pop, push = stack.pop, stack.append
    while stack:
        t, d = pop()
        if type(t) is Struct:
            if d > limit:
                return t
            for a in t.args:
                if type(a) is Struct:
                    push((a, d + 1))
    return None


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
                line, col = Locator(self.text, self.file).line_col(last[STOP])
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
            term = self.parse(_MAX_PRIORITY)
        except RecursionError:
            raise self._error(f"term nested too deeply to read (symbio reads up to {MAX_DEPTH:,} levels)",
                              first) from None
        deep = too_deep(term)
        if deep is not None:
            raise ParseError(f"term nested too deeply: more than {MAX_DEPTH:,} levels (a chain of more than "
                             f"{MAX_DEPTH:,} operators or goals, or a list of more than {MAX_DEPTH:,} "
                             f"elements); symbio reads up to {MAX_DEPTH:,}",
                             deep.loc if deep.loc.line else self._loc(first))
        return term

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
        (SWI's reading, and how :func:`~.terms.to_text` writes ``'{}'(X)``)."""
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
# Directives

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
    data = read_input(path)  # a regular file, at most symbio.files.MAX_INPUT_BYTES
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
