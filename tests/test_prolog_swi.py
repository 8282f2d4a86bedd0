"""symbio's Prolog reader and engine against SWI-Prolog, the reference they imitate.

Two checks, each on a corpus:

* the reader: every ``.pl`` file under ``domains/`` and ``tests/data/``, and a
  generated corpus of terms over DDC's operators, read by
  :class:`~symbio.compiler.ddc.prolog.reader.TermReader` and by SWI's
  ``read_term/3`` with the same operator table (SWI's own extra operators
  hidden, DDC's declared with ``op/3``), must give the same terms and the
  same variable names, and fail on the same clause;
* the engine: on the static knowledge base the front end builds for each
  shipped domain (and ``tests/data/prolog/builtins_kb.pl``, which exercises
  the builtins), every static predicate queried with fresh variables must
  give the same solutions in the same order as SWI, and fail with an error
  where SWI raises one.

Both sides are compared through one canonical rendering: a functor/arity
tree with atoms and strings as code points, integers in decimal, floats as
``%.17e`` and variables numbered by first occurrence.

SWI runs as a ``swipl`` subprocess with a small script (below) that speaks a
line protocol, not through the ``janus-swi`` Python package: janus-swi (1.5.3)
refuses to build against SWI-Prolog older than 9.1.12, and Debian 12's
``swi-prolog-nox`` is 9.0.4. A subprocess needs nothing but ``swipl`` on the
PATH; without it these tests are skipped.

Where symbio differs on purpose (``lexer.py`` and ``reader.py`` list the
reader's choices; the engine has no coroutining, keeps ``[]`` an atom, ...),
the corpora avoid the construct and ``INTENDED``, ``INTENDED_FILES`` and
``INTENDED_ENGINE`` pin each case as a strict xfail with its reason.
"""

from __future__ import annotations

import glob
import os
import random
import shutil
import subprocess

import pytest

from symbio.compiler.ddc.frontend import normalise
from symbio.compiler.ddc.program import load_program
from symbio.compiler.ddc.prolog.engine import Engine, index_clauses
from symbio.compiler.ddc.prolog.lexer import END, EOF, KIND, tokenize
from symbio.compiler.ddc.prolog.operators import OperatorTable, apply_op_directive
from symbio.compiler.ddc.prolog.reader import TermReader, directive_goal, read_source, read_term
from symbio.compiler.ddc.prolog.terms import Atom, Number, String, Struct, Term, Var, list_items, variables
from symbio.errors import GroundingError, ParseError

pytestmark = pytest.mark.skipif(shutil.which("swipl") is None, reason="SWI-Prolog (swipl) is not installed")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "tests", "data")
BUILTINS_KB = os.path.join(DATA, "prolog", "builtins_kb.pl")
# Observation files hold one term whose final period is optional.
SINGLE_TERM_DIRS = (os.path.join("domains", "ddc", "scenarios"), os.path.join("tests", "data", "reader", "observations"))

MAX_SOLUTIONS = 2000   # per query, on both sides (some predicates may enumerate forever)
SWI_TIMEOUT = 120      # seconds for one swipl run

SWI_SCRIPT = r"""
:- use_module(library(solution_sequences)).
:- use_module(library(time)).
:- dynamic found/1.

main :-
    current_prolog_flag(argv, [Mode|Args]),
    set_stream(user_output, encoding(utf8)),
    set_stream(user_input, encoding(utf8)),
    run(Mode, Args).

% --- the operator table: exactly symbio's, in module ddc ----------------------------

reset_ops :-
    forall(( current_op(P, T, ddc:N), \+ want_op(P, T, N) ), catch(op(0, T, ddc:N), _, true)),
    forall(( want_op(P, T, N), N \== ',' ), op(P, T, ddc:N)),   % ',' is fixed, and the same
    set_prolog_flag(ddc:double_quotes, string),
    set_prolog_flag(ddc:back_quotes, string).

obey(T) :-
    nonvar(T), ( T = (:- G) ; T = (?- G) ), !,
    forall(conjunct(G, op(P, K, Ns)), catch(declare(P, K, Ns), _, true)).
obey(_).

conjunct(G, _) :- var(G), !, fail.
conjunct((A, B), X) :- !, ( conjunct(A, X) ; conjunct(B, X) ).
conjunct(G, G).

declare(P, K, Ns) :- is_list(Ns), !, forall(member(N, Ns), op(P, K, ddc:N)).
declare(P, K, N) :- op(P, K, ddc:N).

% --- reading --------------------------------------------------------------------------

run(read, Files) :- forall(member(F, Files), read_file(F)).
run(lines, [File|Directives]) :-
    reset_ops,
    forall(member(D, Directives), (term_string(T, D, [module(ddc)]), obey(T))),
    setup_call_cleanup(open(File, read, S, [encoding(utf8)]), read_lines(S), close(S)).
run(solve, [KB, Queries]) :-
    style_check(-singleton), style_check(-discontiguous),
    kb:load_files(KB, [silent(true)]),
    setup_call_cleanup(open(Queries, read, S, [encoding(utf8)]), solve_all(S), close(S)).

read_file(F) :-
    reset_ops,
    format("F~n"),
    setup_call_cleanup(open(F, read, S, [encoding(utf8)]), read_clauses(S), close(S)).

read_clauses(S) :-
    catch(read_term(S, T, [module(ddc), variable_names(Vs), syntax_errors(error)]), _, (format("E~n"), fail)),
    T \== end_of_file, !,
    show(T, Vs),
    obey(T),
    read_clauses(S).
read_clauses(_).

read_lines(S) :-
    read_line_to_string(S, Line),
    Line \== end_of_file, !,
    string_concat(Line, "\n", Text),
    (   catch(term_string(T, Text, [module(ddc), variable_names(Vs)]), _, fail)
    ->  show(T, Vs)
    ;   format("E~n")
    ),
    read_lines(S).
read_lines(_).

show(T, Vs) :-
    format("T "), canon(T), format(" |"),
    forall(member(N=_, Vs), (format(" "), codes(N))),
    nl.

% --- solving --------------------------------------------------------------------------

solve_all(S) :-
    read_term(S, query(F, A), []), !,
    functor(G, F, A),
    retractall(found(_)),
    catch(with_output_to(string(_),
                         call_with_time_limit(20, forall(limit(@LIMIT@, kb:G), keep(G)))),
          _, assertz(found(error))),
    format("Q~n"),
    forall(found(X), ( X == error -> format("E~n") ; format("S ~s~n", [X]) )),
    solve_all(S).
solve_all(_).

keep(G) :- with_output_to(string(X), canon(G)), assertz(found(X)).

% --- the canonical rendering (Python's canon() writes the same) ------------------------

canon(T) :- term_variables(T, Vs), canon(T, Vs).

canon(T, Vs) :- var(T), !, nth0(I, Vs, V), V == T, !, format("V~d", [I]).
canon(T, _) :- integer(T), !, format("I~d", [T]).
canon(T, _) :- float(T), !, format("F~17e", [T]).
canon(T, _) :- string(T), !, format("S"), codes(T).
canon(T, _) :- T == [], !, format("A"), codes(T).   % SWI 7's [] is not an atom
canon(T, _) :- atom(T), !, format("A"), codes(T).
canon(T, Vs) :-
    compound_name_arity(T, N, A),
    ( N == '[|]' -> Name = '.' ; Name = N ),
    format("C~d", [A]), codes(Name),
    forall(arg(_, T, X), (format(" "), canon(X, Vs))).

codes(X) :- ( X == [] -> atom_codes('[]', Cs) ; atom_codes(X, Cs) ), atomic_list_concat(Cs, ',', Text), format("(~w)", [Text]).

:- initialization(main, main).
"""


# --- the canonical rendering, symbio's side ---------------------------------------------


def canon(t: Term) -> str:
    """``t`` in the rendering SWI_SCRIPT's canon/1 writes."""
    index = {name: i for i, name in enumerate(variables(t))}
    out: list[str] = []
    stack: list = [t]
    while stack:
        x = stack.pop()
        if isinstance(x, str):
            out.append(x)
        elif isinstance(x, Var):
            out.append(f"V{index[x.name]}")
        elif isinstance(x, Number):
            out.append(f"I{x.value}" if isinstance(x.value, int) else "F%.17e" % x.value)
        elif isinstance(x, String):
            out.append("S" + _codes(x.value))
        elif isinstance(x, Atom):
            out.append("A" + _codes(x.name))
        else:
            out.append(f"C{len(x.args)}" + _codes(x.functor))
            for a in reversed(x.args):
                stack.append(a)
                stack.append(" ")
    return "".join(out)


def _codes(text: str) -> str:
    return "(" + ",".join(str(ord(c)) for c in text) + ")"


def shown(t: Term, names) -> str:
    """One ``T`` line of the reading protocol: the term and its variable names."""
    return "T " + canon(t) + " |" + "".join(" " + _codes(n) for n in names)


# --- writing terms for SWI to read back (canonical syntax, no operators) -------------------


def swi_text(t: Term, names: dict[str, str]) -> str:
    """``t`` in canonical syntax SWI reads back as the same term (``names``: one clause's variables)."""
    if isinstance(t, Var):
        return names.setdefault(t.name, f"V{len(names)}")
    if isinstance(t, Atom):
        return "[]" if t.name == "[]" else _quote(t.name, "'")
    if isinstance(t, Number):
        return str(t.value) if isinstance(t.value, int) else _float_text(t.value)
    if isinstance(t, String):
        return _quote(t.value, '"')
    if t.functor == "." and len(t.args) == 2:
        items, tail = list_items(t)
        text = ",".join(swi_text(i, names) for i in items)
        if not (isinstance(tail, Atom) and tail.name == "[]"):
            text += "|" + swi_text(tail, names)
        return "[" + text + "]"
    return _quote(t.functor, "'") + "(" + ",".join(swi_text(a, names) for a in t.args) + ")"


def _quote(text: str, quote: str) -> str:
    out = []
    for c in text:
        if c == "\\" or c == quote:
            out.append("\\" + c)
        elif c < " " or c == "\x7f":
            out.append(f"\\x{ord(c):x}\\")
        else:
            out.append(c)
    return quote + "".join(out) + quote


def _float_text(x: float) -> str:
    if x != x:
        return "1.5NaN"
    if x in (float("inf"), float("-inf")):
        return "1.0Inf" if x > 0 else "-1.0Inf"
    text = repr(x)
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + e + exponent


def swi_ops(table: OperatorTable) -> str:
    """``table`` as the want_op/3 facts SWI_SCRIPT installs in module ddc."""
    facts = []
    for kinds in (table.prefix, table.infix, table.postfix):
        for name, entry in sorted(kinds.items()):
            facts.append(f"want_op({entry[0]}, {entry[1]}, {_quote(name, chr(39))}).")
    return "\n".join(facts) + "\n"


# --- running SWI ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def swipl(tmp_path_factory):
    """A function running SWI_SCRIPT in mode ``mode`` and returning its output lines."""
    work = tmp_path_factory.mktemp("swi")
    script = work / "symbio_check.pl"
    script.write_text(SWI_SCRIPT.replace("@LIMIT@", str(MAX_SOLUTIONS)) + swi_ops(OperatorTable.ddc()), encoding="utf-8")

    def run(mode: str, *args: str) -> list[str]:
        proc = subprocess.run(
            ["swipl", "--no-packs", str(script), mode, *args], cwd=work, capture_output=True,
            text=True, encoding="utf-8", timeout=SWI_TIMEOUT,
        )
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.splitlines()

    run.work = work
    return run


# --- a: the reader ------------------------------------------------------------------------------


def corpus_files() -> list[str]:
    files = glob.glob(os.path.join(ROOT, "domains", "**", "*.pl"), recursive=True)
    files += glob.glob(os.path.join(DATA, "**", "*.pl"), recursive=True)
    return sorted(os.path.relpath(f, ROOT) for f in files)


def symbio_read_file(path: str) -> list[str]:
    """The protocol lines for reading ``path`` clause by clause, ``E`` at the first error."""
    text = read_source(path)
    out = []
    try:
        for clause in TermReader(text, path):
            out.append(shown(clause.term, clause.variable_names))
    except ParseError:
        out.append("E")
    return out


def swi_input(path: str, work) -> str:
    """The file SWI reads for ``path``: a single-term file gets the final period it may omit."""
    if not path.startswith(SINGLE_TERM_DIRS):
        return os.path.join(ROOT, path)
    text = read_source(os.path.join(ROOT, path))
    last = [t for t in tokenize(text, path) if t[KIND] != EOF][-1:]
    if last and last[0][KIND] != END:
        text += "\n.\n"
    copy = work / path.replace(os.sep, "_")
    copy.write_text(text, encoding="utf-8")
    return str(copy)


def symbio_read_single(path: str) -> list[str]:
    try:
        term = read_term(read_source(os.path.join(ROOT, path)), path)
    except ParseError:
        return ["E"]
    names = [n for n in variables(term) if not n.startswith("_G")]
    return [shown(term, names)]


@pytest.fixture(scope="module")
def swi_files(swipl) -> dict[str, list[str]]:
    """SWI's protocol lines for every corpus file, from one swipl run."""
    paths = corpus_files()
    results: list[list[str]] = []
    for line in swipl("read", *(swi_input(p, swipl.work) for p in paths)):
        if line == "F":
            results.append([])
        else:
            results[-1].append(line)
    assert len(results) == len(paths)
    return dict(zip(paths, results))


# Corpus files that show one of those deliberate differences (the file's error is the point).
INTENDED_FILES = {
    os.path.join("tests", "data", "reader", "errors", "missing_char_code.pl"):
        "`0'` before a line end is an error (ISO); SWI reads the code of the newline",
    os.path.join("tests", "data", "reader", "errors", "prefix_too_high.pl"):
        "an argument is read at priority 999 (ISO), so f(:- a) is an error; SWI accepts it",
    os.path.join("tests", "data", "reader", "errors", "priority_clash_argument.pl"):
        "an argument is read at priority 999 (ISO), so foo(a :- b) is an error; SWI accepts it",
    **{os.path.join("tests", "data", "fuzz", case): "a term nested past 2,000 levels (reader.MAX_DEPTH) is an "
       "error at its place: the compiler's walks over terms recurse; SWI reads it"
       for case in ("02-recursion-ddc-frontend-is-static/wandering.pl",
                    "05-recursion-ddc-terms-to-text/mission_clumsy.pl",
                    "06-recursion-ddc-rules-literal/mission_world.pl")},
}


def _file_params():
    return [pytest.param(p, marks=pytest.mark.xfail(strict=True, reason=INTENDED_FILES[p])) if p in INTENDED_FILES
            else p for p in corpus_files()]


@pytest.mark.parametrize("path", _file_params())
def test_reader_agrees_with_swi_on_file(path, swi_files):
    if path.startswith(SINGLE_TERM_DIRS):
        ours = symbio_read_single(path)
    else:
        ours = symbio_read_file(os.path.join(ROOT, path))
    assert ours == swi_files[path]


# The generated corpus: terms over DDC's operators (and three declared here, so
# postfix operators occur), printed with the priorities the table gives, with
# random spacing and redundant parentheses.
CORPUS_OPS = (":- op(100, yf, ++).", ":- op(750, xf, done).", ":- op(300, fy, ~~).")
INFIX = (":=", "<-", "pr", "~", "~=", ":", ";", "->", "*->", ",", "=", "\\=", "==", "is", "=..", "<", "=<",
         "@<", "=:=", "+", "-", "/\\", "*", "/", "//", "mod", "rem", "<<", "**", "^", ":-", "-->")
PREFIX = ("-", "+", "\\", "\\+", "~~", ":-", "dynamic", "?-")
POSTFIX = ("++", "done")
PLAIN_ATOMS = ("a", "b", "foo", "t", "none", "[]", "{}", "'hello world'", "'it''s'", "'A'", "'\\n'",
               "'\\x41\\'", "'don\\'t'", "'[]'", "'{}'", "''", "'\u00e9t\u00e9'")
NUMBERS = ("0", "7", "42", "1", "0x1f", "0o17", "0b101", "0'a", "0' ", "0'''", "0'\\n", "123456789012345678901234",
           "1.5", "2.0e10", "1e10", "2.5e-3", "0.1", "-1", "-7", "-0.5", "-2.5e3", "-0'a", "-0x10")
STRINGS = ('"ab"', '"a\\"b"', '""', '"x""y"', '"tab\\there"', "`bq`")
VARS = ("X", "Y", "_", "_Z", "Time", "X1")


class CorpusWriter:
    """Random terms as text, valid under the corpus' operator table."""

    def __init__(self, seed: int, sloppy: float = 0.0):
        self.rng = random.Random(seed)
        self.ops = _corpus_table()
        self.sloppy = sloppy

    def term(self, depth: int) -> tuple[str, int]:
        """Text of a random term and its priority (0 for a primary term)."""
        rng = self.rng
        if depth <= 0 or rng.random() < 0.25:
            return self.leaf(), 0
        pick = rng.random()
        if pick < 0.45:
            name = rng.choice(INFIX)
            priority, kind, left_max, right_max = self.ops.infix[name]
            left = self.operand(depth - 1, left_max)
            right = self.operand(depth - 1, right_max)
            if name == ",":
                return f"{left}, {right}", priority
            # `h:t` as DDC writes time tags; elsewhere spaces keep graphic tokens apart
            tight = name == ":" and left[-1:].isalnum() and right[:1].isalnum() and rng.random() < 0.5
            sep = "" if tight else " "
            return f"{left}{sep}{name}{sep}{right}", priority
        if pick < 0.6:
            name = rng.choice(PREFIX)
            priority, kind, arg_max = self.ops.prefix[name]
            arg = self.operand(depth - 1, arg_max, after_prefix=True)
            return f"{name} {arg}", priority
        if pick < 0.7:
            name = rng.choice(POSTFIX)
            priority, kind, arg_max = self.ops.postfix[name]
            return f"{self.operand(depth - 1, arg_max)} {name}", priority
        if pick < 0.85:
            functor = rng.choice(("f", "g", "'quoted f'", "-", "=", ";", "'~'", "[]", "{}"))
            args = ", ".join(self.argument(depth - 1) for _ in range(rng.randint(1, 3)))
            return f"{functor}({args})", 0
        if pick < 0.95:
            items = ", ".join(self.argument(depth - 1) for _ in range(rng.randint(1, 3)))
            tail = f"|{rng.choice(VARS)}" if rng.random() < 0.3 else ""
            return f"[{items}{tail}]", 0
        return "{" + self.term(depth - 1)[0] + "}", 0

    def operand(self, depth: int, max_priority: int, after_prefix: bool = False) -> str:
        text, priority = self.term(depth)
        if priority > max_priority and self.rng.random() < self.sloppy:
            return text   # a missing pair of brackets: both readers must reject or agree
        if priority > max_priority or self.rng.random() < 0.1:
            return f"({text})"
        if after_prefix and text[:1].isdigit():
            return text   # `- 1` is -(1): the space keeps it from being the number -1
        return text

    def argument(self, depth: int) -> str:
        if self.rng.random() < 0.1:   # an operator as an atom argument
            return self.rng.choice(("-", "+", "~", ":=", "pr", "\\+", "++", ":-"))
        return self.operand(depth, 999)

    def leaf(self) -> str:
        rng = self.rng
        pick = rng.random()
        if pick < 0.35:
            return rng.choice(PLAIN_ATOMS)
        if pick < 0.6:
            return rng.choice(NUMBERS)
        if pick < 0.7:
            return rng.choice(STRINGS)
        if pick < 0.9:
            return rng.choice(VARS)
        return "(" + rng.choice(("-", "~", ":=", "pr", "+", "\\+", "done")) + ")"


# Hand-written lines: the corners of the number, operator and quoting rules.
EDGE_LINES = (
    "- 1", "-1", "-(1)", "- (1)", "-(-(1))", "- -1", "a - -1", "a -1", "a- 1", "1 - -1", "-1^2", "- 1^2",
    "- a^2", "- (a) * b", "-(a) * b", "-(a, b)", "- (a, b)", "\\+a, b", "\\+ (a, b)", "f(- 1)", "f(-1)",
    "f(-)", "f(- , a)", "[-]", "[-, +]", "(-) = (+)", "- - a", "a * - b", "h:t+1", "located(X):t+1 ~ val(R)",
    "a:b:c", "a:=b~c", "x ~= (none, none)", "x ~ finite([0.7:true, 0.3:false]) := y", "a <- b, c",
    "a pr 0.5", "{a, b}", "'{}'(x)", "{}", "[](x)", "'[]'", "[a|[]]", "[a, b|T]", "\"a\"\"b\"", "'it''s'",
    "0'\\s", "0' ", "0''", "0'''", "1.0e10", "1e10", "0x1F", "0o17", "0b101", "'\\x41\\'", "'\\101\\'",
    "f(a, (b :- c))", "(a :- b)", "a = \\ b", "\\ \\ a", "x ++ ++", "x done", "(x done) = y", "~~ ~~ a",
    "- x ++", "dynamic foo/1", ":- dynamic foo/1, bar/2", "f(;, '|', '[]')", "`abc`", "a=..b", "X = Y",
    "p :- \\+ q, ( r -> s ; t )", "p :- ( a *-> b ; c )", "f((a;b))", "- (-)", "'hello'(1)", "\"\\x41\\\"",
)


def _corpus_table() -> OperatorTable:
    ops = OperatorTable.ddc()
    for directive in CORPUS_OPS:
        apply_op_directive(directive_goal(read_term(directive, "<corpus>")), ops)
    return ops


def corpus_lines() -> list[str]:
    """The generated corpus: the hand-written corners, then 300 random terms (seed 2024)."""
    writer = CorpusWriter(2024)
    generated = [writer.term(4)[0] for _ in range(300)]
    return list(EDGE_LINES) + generated


def symbio_read_line(line: str, ops: OperatorTable) -> str:
    try:
        term = read_term(line, "<corpus>", ops)
    except ParseError:
        return "E"
    names = [n for n in variables(term) if not n.startswith("_G")]
    return shown(term, names)


def test_reader_agrees_with_swi_on_generated_corpus(swipl):
    lines = corpus_lines()
    path = swipl.work / "corpus.txt"
    # SWI obeys CORPUS_OPS before it reads the lines; symbio's table has them applied.
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    theirs = swipl("lines", str(path), *CORPUS_OPS)
    ops = _corpus_table()
    ours = [symbio_read_line(line, ops) for line in lines]
    assert len(theirs) == len(lines)
    differ = [(line, o, s) for line, o, s in zip(lines, ours, theirs) if o != s]
    assert not differ, "\n".join(f"{line!r}\n  symbio: {o}\n  swi:    {s}" for line, o, s in differ[:20])
    assert sum(1 for o in ours if o == "E") < len(lines) // 10   # the corpus is mostly valid terms


def test_reader_rejects_or_agrees_on_sloppy_corpus(swipl):
    """Terms that drop a third of the brackets they need: where symbio reads one, SWI
    reads the same term. symbio may reject what SWI reads: an argument or list
    element above priority 999 (see INTENDED), which dropped brackets make often."""
    writer = CorpusWriter(7, sloppy=0.3)
    lines = [writer.term(4)[0] for _ in range(300)]
    path = swipl.work / "sloppy.txt"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    theirs = swipl("lines", str(path), *CORPUS_OPS)
    ops = _corpus_table()
    ours = [symbio_read_line(line, ops) for line in lines]
    assert len(theirs) == len(lines)
    differ = [(line, o, s) for line, o, s in zip(lines, ours, theirs) if o != s and o != "E"]
    assert not differ, "\n".join(f"{line!r}\n  symbio: {o}\n  swi:    {s}" for line, o, s in differ[:20])
    assert ours.count("E") > theirs.count("E") > 0   # the corpus does hold errors of both kinds


# Where symbio reads differently from SWI on purpose (reader.py and lexer.py say why).
INTENDED = {
    "a | b": "an infix `|` reads as `;` (YAP, which HYPE runs on); SWI 7 keeps '|'(a, b)",
    "f(a :- b)": "an argument is read at priority 999 (ISO); SWI accepts a 1200 term there",
    "f(a ; b)": "an argument is read at priority 999 (ISO), so `;` (1100) needs parentheses; SWI accepts it",
    "[a :- b]": "a list element is read at priority 999 (ISO); SWI accepts a 1200 term there",
}


@pytest.mark.parametrize(
    "line", [pytest.param(line, marks=pytest.mark.xfail(strict=True, reason=why)) for line, why in INTENDED.items()]
)
def test_intended_differences(line, swipl):
    path = swipl.work / "intended.txt"
    path.write_text(line + "\n", encoding="utf-8")
    theirs = swipl("lines", str(path))
    assert symbio_read_line(line, OperatorTable.ddc()) == theirs[0]


# --- b: the engine -------------------------------------------------------------------------------


def engine_domains() -> list[str]:
    files = sorted(glob.glob(os.path.join(ROOT, "domains", "ddc", "*.pl")))
    return [os.path.relpath(f, ROOT) for f in files] + [os.path.relpath(BUILTINS_KB, ROOT)]


def symbio_answers(engine, indicator: str) -> list[str]:
    name, arity = indicator.rsplit("/", 1)
    n = int(arity)
    goal: Term = Struct(name, tuple(Var(f"_Q{i}") for i in range(n))) if n else Atom(name)
    out = ["Q"]
    try:
        for env in engine.solve(goal):
            out.append("S " + canon(env.resolve(goal)))
            if len(out) > MAX_SOLUTIONS:
                break
    except GroundingError:
        out.append("E")
    return out


@pytest.mark.parametrize("domain", engine_domains())
def test_engine_agrees_with_swi_on_static_predicates(domain, swipl):
    engine = normalise(load_program(os.path.join(ROOT, domain)), []).engine
    indicators = list(engine.clauses)
    kb = swipl.work / (os.path.basename(domain) + ".kb.pl")
    with open(kb, "w", encoding="utf-8") as out:
        for ind in indicators:
            for head, body in engine.clauses[ind]:
                names: dict[str, str] = {}
                out.write(f"{swi_text(head, names)} :- {swi_text(body, names)}.\n")
    queries = swipl.work / (os.path.basename(domain) + ".queries")
    queries.write_text("".join(f"query({_quote(name, chr(39))}, {arity}).\n"
                               for name, arity in (ind.rsplit("/", 1) for ind in indicators)), encoding="utf-8")
    theirs = swipl("solve", str(kb), str(queries))
    ours = [line for ind in indicators for line in symbio_answers(engine, ind)]
    assert split_queries(ours, indicators) == split_queries(theirs, indicators)


def split_queries(lines: list[str], indicators: list[str]) -> dict[str, list[str]]:
    """Protocol lines grouped by query, so a failure names the predicate."""
    groups: list[list[str]] = []
    for line in lines:
        if line == "Q":
            groups.append([])
        else:
            groups[-1].append(line)
    assert len(groups) == len(indicators)
    return dict(zip(indicators, groups))


# Where the engine differs from SWI on purpose: each goal is the body of q(R).
INTENDED_ENGINE = {
    "compare(R, \"s\", a)": "symbio orders Var < Number < Atom < String < Compound (engine.order_key); "
                             "SWI 9 puts strings before atoms",
    "( atom([]) -> R = atom ; R = not_atom )": "[] is an atom, as in YAP and ISO; SWI 7 made it a reserved symbol",
    "R is log(2, 8)": "symbio evaluates YAP's log/2 (and log2/1); SWI 9.0.4 has neither",
    "aggregate_all(count(X), member(X, [a, b]), R)": "symbio accepts count(Template) in aggregate_all/3; "
                                                     "SWI reads it as a template of aggregations",
    "dif(R, a)": "no coroutining: dif/2 is \\=/2 at the time of the call; SWI delays it until R is bound",
    "once(length(R, _))": "length/2 needs a list or a length; SWI enumerates lists of growing length",
}


@pytest.mark.parametrize(
    "body", [pytest.param(b, marks=pytest.mark.xfail(strict=True, reason=why)) for b, why in INTENDED_ENGINE.items()]
)
def test_engine_intended_differences(body, swipl):
    head, goal = read_term(f"q(R) :- {body}", "<intended>").args
    engine = Engine(index_clauses([(head, goal)]))
    names: dict[str, str] = {}
    kb = swipl.work / "intended_kb.pl"
    kb.write_text(f"{swi_text(head, names)} :- {swi_text(goal, names)}.\n", encoding="utf-8")
    queries = swipl.work / "intended.queries"
    queries.write_text("query(q, 1).\n", encoding="utf-8")
    assert symbio_answers(engine, "q/1")[:4] == swipl("solve", str(kb), str(queries))[:4]
