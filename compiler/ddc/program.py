"""The clause model of a DDC domain: every clause of the program, classified.

:func:`load_program` reads a domain file, follows its ``include``,
``use_module`` and ``ensure_loaded`` directives (relative to the including
file; HYPE's own libraries and ``library(...)`` are skipped even when absent),
and classifies every clause in text order, an included file's clauses standing
at the directive's place:

=================================  ==================================================
``p(a).`` / ``p(X) :- B.``         :class:`StaticClause`
``builtin(p(_)).``                 :class:`BuiltinDecl`
``h:t+1 ~ D := B.`` ``h ~ D.``     :class:`DistClause` (``:=`` and ``<-`` are synonyms)
``h:t := B.`` ``h:t.`` ``h <- B``  :class:`DetClause` (deterministic, timed or not)
``C pr P.``                        :class:`PrClause` (the priority variant)
``symbio_default(P, V)``           :class:`SymbioDefault` (directive or fact)
``symbio_undefined(P)``            :class:`SymbioUndefined` (directive or fact)
=================================  ==================================================

Directives are obeyed (``op/3``, the loading ones) or skipped with a note;
they are listed in :attr:`Program.directives`, never in the clauses. The
small functions :func:`split_clause` and :func:`split_time` are the ones the
classification uses, for the grounder to reuse on bodies.
"""

from __future__ import annotations

import enum
import os
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Union

from ...errors import Location, ParseError, UsageError
from .prolog.operators import OperatorTable
from .prolog.reader import ReadClause, TermReader, directive_goal, paused_gc, read_source
from .prolog.terms import NOWHERE, Atom, Number, String, Struct, Term, Var, to_text

TRUE = Atom("true")

# use_module targets that are HYPE's own Prolog libraries, skipped even when absent.
HYPE_LIBRARIES = frozenset({"planning", "dcpf", "distributionalclause", "sst"})
# Predicates HYPE's planner helpers define that symbio does not execute.
HYPE_HELPERS = frozenset({"getparam", "setparam", "plotepisode", "plotV", "score", "par", "maxV"})


class Time(str, enum.Enum):
    """The time tag of a timed head or body literal; equal to its text (``Time.NEXT == "t+1"``)."""

    INIT = "0"      # h:0, the prior of the initial state
    NOW = "t"       # h:t, at the current step
    NEXT = "t+1"    # h:t+1, at the next step

    def __str__(self) -> str:
        return self.value


# ---------------------------------------------------------------------------
# Splitting terms

def split_time(term: Term) -> tuple[Term, Time | None]:
    """``h:t+1`` is ``(h, NEXT)``, ``h:t`` ``(h, NOW)``, ``h:0`` ``(h, INIT)``; else ``(term, None)``.

    Lenient: any other term, including ``m:g`` with a module-like tag, is
    untimed. :func:`head_time` is the strict variant for clause heads.
    """
    if isinstance(term, Struct) and term.arity == 2:
        left, right = term.args
        if term.functor == ":":
            if isinstance(right, Atom) and right.name == "t":
                return left, Time.NOW
            if isinstance(right, Number) and right.value == 0 and isinstance(right.value, int):
                return left, Time.INIT
        elif (term.functor == "+" and isinstance(right, Number) and right.value == 1
              and isinstance(right.value, int) and isinstance(left, Struct) and left.functor == ":"
              and left.arity == 2 and isinstance(left.args[1], Atom) and left.args[1].name == "t"):
            return left.args[0], Time.NEXT
    return term, None


def head_time(head: Term) -> tuple[Term, Time | None]:
    """:func:`split_time` for the head of a DDC clause; an unsupported tag is a ParseError."""
    inner, time = split_time(head)
    if time is None and isinstance(head, Struct) and head.arity == 2:
        tagged = head.args[0] if head.functor == "+" else head
        if isinstance(tagged, Struct) and tagged.functor == ":" and tagged.arity == 2:
            raise ParseError(f"unsupported time tag in `{to_text(head)}`: symbio reads h:t+1, h:t and h:0",
                             head.loc)
    return inner, time


def split_clause(term: Term) -> tuple[str | None, Term, Term]:
    """``(arrow, head, body)`` of a clause: arrow ``:-``, ``:=``, ``<-`` or None (body ``true``)."""
    if isinstance(term, Struct) and term.arity == 2 and term.functor in (":-", ":=", "<-"):
        return term.functor, term.args[0], term.args[1]
    return None, term, TRUE


def split_distribution(term: Term) -> tuple[Term, Term] | None:
    """``(head, distribution)`` of ``head ~ distribution``, else None."""
    if isinstance(term, Struct) and term.functor == "~" and term.arity == 2:
        return term.args[0], term.args[1]
    return None


def head_indicator(head: Term) -> str | None:
    """``name/arity`` of a head; None for a variable head (a template clause)."""
    if isinstance(head, Atom):
        return f"{head.name}/0"
    if isinstance(head, Struct):
        return head.indicator
    return None


# ---------------------------------------------------------------------------
# Clause kinds. Each keeps the whole clause term, its location and its text.

@dataclass(frozen=True, slots=True)
class StaticClause:
    """A Prolog fact (body ``true``) or rule of the static knowledge base."""

    head: Term
    body: Term
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)

    @property
    def is_fact(self) -> bool:
        return self.body == TRUE

    @property
    def indicator(self) -> str | None:
        return head_indicator(self.head)


@dataclass(frozen=True, slots=True)
class BuiltinDecl:
    """``builtin(p(_))``: ``p`` is a static predicate timed bodies may call."""

    pattern: Term
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class DistClause:
    """``head:time ~ dist := body`` (or ``<-``, or no body: ``head ~ dist.``)."""

    head: Term
    time: Time | None
    dist: Term
    body: Term
    arrow: str | None = ":="
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)

    @property
    def indicator(self) -> str | None:
        return head_indicator(self.head)


@dataclass(frozen=True, slots=True)
class DetClause:
    """A deterministic DDC clause: ``h:t := body``, ``h:t+1 <- body``, ``h:t.``,
    or untimed ``h <- body`` (DC's deterministic rule)."""

    head: Term
    time: Time | None
    body: Term
    arrow: str | None = ":="
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)

    @property
    def indicator(self) -> str | None:
        return head_indicator(self.head)


@dataclass(frozen=True, slots=True)
class PrClause:
    """``Clause pr Priority``: a clause (classified) with its priority term."""

    clause: "Clause"
    priority: Term
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class SymbioDefault:
    """``symbio_default(Pattern, Value)``: the declared default value of matching variables."""

    pattern: Term
    value: Term
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class SymbioUndefined:
    """``symbio_undefined(Pattern)``: matching variables keep HYPE's "undefined" default."""

    pattern: Term
    loc: Location = field(default=NOWHERE, compare=False)
    term: Term = field(default=TRUE, compare=False, repr=False)
    text: str = field(default="", compare=False, repr=False)


Clause = Union[StaticClause, BuiltinDecl, DistClause, DetClause, PrClause, SymbioDefault, SymbioUndefined]


@dataclass(frozen=True, slots=True)
class Directive:
    """A ``:- Goal`` directive (one conjunct of it) and what the loader did with it.

    ``action`` is ``op`` (applied while reading), ``load`` (the file was read
    in place), ``library`` (a HYPE or Prolog library, skipped), ``loaded``
    (a module already loaded, skipped), ``declaration`` (became a clause) or
    ``skipped``.
    """

    goal: Term
    action: str
    loc: Location = field(default=NOWHERE, compare=False)
    path: str | None = None   # the file read, for ``load``


# ---------------------------------------------------------------------------
# Classification

def classify(clause: ReadClause) -> Clause:
    """The kind of one (non-directive) clause; ParseError for an impossible head."""
    return _classify(clause.term, clause.loc, clause.text)


def _classify(term: Term, loc: Location, text: str) -> Clause:
    if isinstance(term, Struct) and term.functor == "pr" and term.arity == 2:
        inner = term.args[0]
        return PrClause(_classify(inner, inner.loc, text), term.args[1], loc, term, text)
    arrow, head, body = split_clause(term)
    if arrow == ":-":
        return StaticClause(_static_head(head), body, loc, term, text)
    dist = split_distribution(head)
    if dist is not None:
        timed, distribution = dist
        inner, time = head_time(timed)
        return DistClause(_ddc_head(inner), time, distribution, body, arrow, loc, term, text)
    if arrow is not None:
        inner, time = head_time(head)
        return DetClause(_ddc_head(inner), time, body, arrow, loc, term, text)
    inner, time = split_time(head)
    if time is not None:
        return DetClause(_ddc_head(inner), time, TRUE, None, loc, term, text)
    declaration = _declaration(head, loc, text)
    if declaration is not None:
        return declaration
    return StaticClause(_static_head(head), TRUE, loc, term, text)


def _declaration(goal: Term, loc: Location, text: str) -> Clause | None:
    """``builtin/1``, ``symbio_default/2`` and ``symbio_undefined/1``, else None."""
    if not isinstance(goal, Struct) or goal.functor not in ("builtin", "symbio_default", "symbio_undefined"):
        return None
    wanted = {"builtin": 1, "symbio_default": 2, "symbio_undefined": 1}[goal.functor]
    if goal.arity != wanted:
        if goal.functor == "builtin":
            return None    # some other builtin/N: an ordinary fact
        shape = "symbio_default(Pattern, Value)" if wanted == 2 else "symbio_undefined(Pattern)"
        raise ParseError(f"`{goal.functor}` takes {wanted} argument{'s' * (wanted > 1)}: {shape}", goal.loc)
    if goal.functor == "builtin":
        return BuiltinDecl(goal.args[0], loc, goal, text)
    if goal.functor == "symbio_default":
        return SymbioDefault(goal.args[0], goal.args[1], loc, goal, text)
    return SymbioUndefined(goal.args[0], loc, goal, text)


def _static_head(head: Term) -> Term:
    if isinstance(head, (Atom, Struct)):
        return head
    raise ParseError(f"a clause head must be an atom or a compound term, not `{to_text(head)}`", head.loc)


def _ddc_head(head: Term) -> Term:
    if isinstance(head, (Atom, Struct, Var)):   # a variable head is a template (observation copying)
        return head
    raise ParseError(f"the head of a DDC clause must be an atom, a compound or a variable, "
                     f"not `{to_text(head)}`", head.loc)


# ---------------------------------------------------------------------------
# The program

@dataclass(frozen=True, slots=True)
class Program:
    """Every clause of a domain in text order, with what loading it noticed.

    ``by_predicate`` maps a head's ``name/arity`` (the untimed head: ``located/1``
    holds both ``located(X):t+1 ~ ...`` and a static ``located/1``) to its
    clauses in text order; clauses with a variable head are under ``None``.
    ``helpers`` are the HYPE planner-helper predicates the program defines
    (symbio does not run them; ``maxV`` clauses stay in ``clauses``).
    """

    path: str
    clauses: tuple[Clause, ...]
    directives: tuple[Directive, ...] = ()
    files: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    helpers: tuple[str, ...] = ()
    by_predicate: Mapping[str | None, tuple[Clause, ...]] = field(
        default_factory=lambda: MappingProxyType({}), compare=False, repr=False)
    ops: OperatorTable | None = field(default=None, compare=False, repr=False)

    def of_kind(self, *kinds: type) -> tuple[Clause, ...]:
        """The clauses of the given kinds, in text order."""
        return tuple(c for c in self.clauses if isinstance(c, kinds))

    def definitions(self, indicator: str | None) -> tuple[Clause, ...]:
        """The clauses whose (untimed) head is ``indicator`` (e.g. ``"located/1"``)."""
        return self.by_predicate.get(indicator, ())

    @property
    def static(self) -> tuple[StaticClause, ...]:
        return self.of_kind(StaticClause)

    @property
    def distributional(self) -> tuple[DistClause, ...]:
        return self.of_kind(DistClause)

    @property
    def deterministic(self) -> tuple[DetClause, ...]:
        return self.of_kind(DetClause)

    @property
    def builtins(self) -> tuple[BuiltinDecl, ...]:
        return self.of_kind(BuiltinDecl)


def load_program(path: str) -> Program:
    """Read and classify a DDC domain file and everything it includes."""
    text = _read_root(path)
    return _Loader().run(text, path)


def load_program_text(text: str, file: str = "<string>") -> Program:
    """:func:`load_program` on text; includes are relative to ``file``'s directory."""
    return _Loader().run(text, file)


def _read_root(path: str) -> str:
    try:
        return read_source(path)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None


_LOADERS = ("include", "use_module", "ensure_loaded")   # use_module/2 too


class _Loader:
    """One load: the clause list, the stack of files being read, the notes."""

    def __init__(self):
        self.clauses: list[Clause] = []
        self.directives: list[Directive] = []
        self.notes: list[str] = []
        self.files: list[str] = []
        self.stack: list[str] = []       # real paths of the files being read, outermost first
        self.loaded: set[str] = set()    # real paths of every file read

    def run(self, text: str, file: str) -> Program:
        with paused_gc():
            ops = self._read(text, file, OperatorTable.ddc())
        return self._program(file, ops)

    def _read(self, text: str, file: str, ops: OperatorTable) -> OperatorTable:
        """Read one file's clauses into the program; returns the operator table it leaves."""
        real = os.path.realpath(file)
        self.stack.append(real)
        self.loaded.add(real)
        self.files.append(file)
        reader = TermReader(text, file, ops)
        for clause in reader:
            goal = directive_goal(clause.term)
            if goal is None:
                self._add(classify(clause))
                continue
            for part in _conjuncts(goal):
                reader.ops = self._directive(part, clause, file, reader.ops)
        self.stack.pop()
        return reader.ops

    def _add(self, clause: Clause) -> None:
        self.clauses.append(clause)
        if isinstance(clause, StaticClause) and split_distribution(clause.head) is not None:
            self.notes.append(f"{clause.loc}: `{to_text(clause.head)}` is defined with `:-`, so it is "
                              f"a Prolog rule for ~/2, not a distributional clause (use `:=`)")

    def _directive(self, goal: Term, clause: ReadClause, file: str, ops: OperatorTable) -> OperatorTable:
        loc = getattr(goal, "loc", clause.loc)
        name = goal.functor if isinstance(goal, Struct) else goal.name if isinstance(goal, Atom) else None
        if name == "op" and isinstance(goal, Struct) and goal.arity == 3:
            self.directives.append(Directive(goal, "op", loc))   # the reader applied it
            return ops
        if isinstance(goal, Struct) and (goal.arity == 1 and name in _LOADERS
                                         or goal.arity == 2 and name == "use_module"):
            return self._load(goal, loc, file, ops)
        declaration = _declaration(goal, loc, clause.text)
        if declaration is not None:
            self.clauses.append(declaration)
            self.directives.append(Directive(goal, "declaration", loc))
            return ops
        self.directives.append(Directive(goal, "skipped", loc))
        self.notes.append(f"{loc}: skipped directive `:- {to_text(goal)}` (symbio does not run directives)")
        return ops

    def _load(self, goal: Struct, loc: Location, file: str, ops: OperatorTable) -> OperatorTable:
        kind = goal.functor
        spec = goal.args[0]
        if isinstance(spec, Struct) and spec.functor == "library" and spec.arity == 1:
            self.directives.append(Directive(goal, "library", loc))
            self.notes.append(f"{loc}: skipped `{kind}` of Prolog library `{to_text(spec)}`")
            return ops
        name = _file_name(spec)
        if name is None:
            raise ParseError(f"{kind}/{goal.arity}: cannot read a file name in `{to_text(spec)}`", loc)
        base = os.path.basename(name)
        if kind != "include" and (base[:-3] if base.endswith(".pl") else base) in HYPE_LIBRARIES:
            self.directives.append(Directive(goal, "library", loc))
            self.notes.append(f"{loc}: skipped HYPE library `{name}` (symbio implements the planner itself)")
            return ops
        path, tried = _resolve(name, file)
        if path is None:
            raise ParseError(f"{kind}: cannot find `{name}` (looked for {' and '.join(tried)})", loc)
        real = os.path.realpath(path)
        if real in self.stack:
            chain = self._files_on_stack() + [path]
            raise ParseError(f"{kind} cycle: " + " -> ".join(chain), loc)
        if kind != "include" and real in self.loaded:
            self.directives.append(Directive(goal, "loaded", loc, path))
            return ops
        try:
            text = read_source(path)
        except OSError as exc:
            raise ParseError(f"{kind}: cannot read {path}: {exc.strerror}", loc) from None
        self.directives.append(Directive(goal, "load", loc, path))
        return self._read(text, path, ops)

    def _files_on_stack(self) -> list[str]:
        by_real = {os.path.realpath(f): f for f in self.files}
        return [by_real.get(r, r) for r in self.stack]

    def _program(self, path: str, ops: OperatorTable) -> Program:
        index: dict[str | None, list[Clause]] = {}
        helpers: dict[str, Location] = {}
        for clause in self.clauses:
            target = clause.clause if isinstance(clause, PrClause) else clause
            head = getattr(target, "head", None)
            if head is None:
                continue
            key = head_indicator(head)
            index.setdefault(key, []).append(clause)
            if key is not None and key.split("/")[0] in HYPE_HELPERS:
                helpers.setdefault(key, clause.loc)
        notes = list(self.notes)
        if helpers:
            listed = ", ".join(f"{k} ({loc})" for k, loc in helpers.items())
            kept = " (maxV clauses stay available to the grounder)" if any(k.startswith("maxV/") for k in helpers) else ""
            notes.append(f"HYPE planner helpers symbio does not run: {listed}{kept}")
        return Program(
            path=path,
            clauses=tuple(self.clauses),
            directives=tuple(self.directives),
            files=tuple(self.files),
            notes=tuple(notes),
            helpers=tuple(helpers),
            by_predicate=MappingProxyType({k: tuple(v) for k, v in index.items()}),
            ops=ops,
        )


def _conjuncts(goal: Term) -> list[Term]:
    out = []
    while isinstance(goal, Struct) and goal.functor == "," and goal.arity == 2:
        out.append(goal.args[0])
        goal = goal.args[1]
    out.append(goal)
    return out


def _file_name(spec: Term) -> str | None:
    """The path named by ``foo``, ``'sub/foo.pl'``, ``"foo"`` or ``sub/foo``."""
    if isinstance(spec, Atom):
        return spec.name
    if isinstance(spec, String):
        return spec.value
    if isinstance(spec, Struct) and spec.functor == "/" and spec.arity == 2:
        left, right = _file_name(spec.args[0]), _file_name(spec.args[1])
        if left is not None and right is not None:
            return f"{left}/{right}"
    return None


def _resolve(name: str, including: str) -> tuple[str | None, list[str]]:
    """The file ``name`` names, relative to the including file: ``name``, then ``name.pl``."""
    base = os.path.dirname(including)
    path = os.path.normpath(os.path.join(base, name))
    tried = [path] if path.endswith(".pl") else [path, path + ".pl"]
    for candidate in tried:
        if os.path.isfile(candidate):
            return candidate, tried
    return None, tried
