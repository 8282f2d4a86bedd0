"""The relaxed-reachability grounding of DDC clauses in ASP, solved by clingo.

The static knowledge base and the static parts of the timed clauses become
an ASP program; value tests become ``symbio_val(X, V)``, action tests
``symbio_act(A)``, observations ``symbio_obs(K, V)``, and every timed clause
(one rule per disjunctive path of its body) derives ``symbio_inst(R, P,
(Vars))`` for each of its ground instances and, from them, the values and
actions it makes reachable. The program is stratified, so grounding alone
computes its unique answer set: the fixpoint, as Fast Downward's Datalog
reachability does. Negative value tests are left out (the relaxation); the
lowering puts them back exactly.

clingo returns sets; HYPE's first-match semantics needs Prolog's order, so
each instance gets a rank: per literal of its path, the position of its
ground instance among that literal's solutions (fact order, the Prolog order
of a derived predicate's answers, list position, ...). What ASP cannot
express (floats in arithmetic, ``findall``, if-then-else, cuts, partial
lists) is left to the Python grounder; :class:`AspGrounder` says which
clauses and why.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ...errors import GroundingError
from .prolog.bridge import from_value, to_value
from .prolog.engine import Engine, Env
from .ground import Instance, Reach
from .rules import (
    ADM,
    NEXT,
    PRIOR,
    STEP,
    ActionTest,
    Body,
    Disj,
    Negation,
    ObsTest,
    StaticGoal,
    TimedRule,
    ValueTest,
    Wanted,
)
from .prolog.terms import Atom, Number, String, Struct, Term, Var, list_items, location, to_text
from ..ir.values import Compound, Value, sort_key


class NotAsp(Exception):
    """This construct has no ASP translation here (the reason is the message)."""


class Inexact(Exception):
    """clingo's 32-bit integer arithmetic could not compute a goal exactly.

    Raised after grounding when a check rule fired: some value reached by the
    relaxed fixpoint leaves clingo's integers in an operation (or is not an
    integer where arithmetic needs one). The caller grounds the domain in
    Python instead, whose integers are exact.
    """

    def __init__(self, reason: str, location):
        super().__init__(reason)
        self.reason = reason
        self.location = location


_IDENT = re.compile(r"^[a-z][A-Za-z0-9_]*$")
_RESERVED_WORDS = {"not", "inf", "sup"}
_INT_LIMIT = 2**31 - 1
_INT_MIN, _INT_MAX = -(2**31), 2**31 - 1   # clingo's integers; arithmetic wraps outside
_HALF = 2**30                              # |a|, |b| < 2**30: a + b and a - b fit
_ROOT = 46340                              # 46340**2 < 2**31 - 1: a * b fits


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _name_ok(name: str) -> bool:
    return bool(_IDENT.match(name)) and not name.startswith("symbio_") and name not in _RESERVED_WORDS


# --- terms ---------------------------------------------------------------------------


class TermEncoder:
    """Prolog terms <-> clingo terms; logic variables get ASP variable names."""

    def __init__(self):
        self.var_names: dict[str, str] = {}

    def var(self, name: str) -> str:
        v = self.var_names.get(name)
        if v is None:
            v = self.var_names[name] = f"V{len(self.var_names)}"
        return v

    def term(self, t: Term) -> str:
        if isinstance(t, Var):
            return self.var(t.name)
        if isinstance(t, Atom):
            return t.name if _name_ok(t.name) else f"symbio_a({_quote(t.name)})"
        if isinstance(t, Number):
            if isinstance(t.value, float):
                return f"symbio_f({_quote(repr(t.value))})"
            if abs(t.value) <= _INT_LIMIT:
                return str(t.value)
            return f"symbio_i({_quote(str(t.value))})"
        if isinstance(t, String):
            return f"symbio_s({_quote(t.value)})"
        if isinstance(t, Struct):
            args = ",".join(self.term(a) for a in t.args)
            if _name_ok(t.functor):
                return f"{t.functor}({args})"
            return f"symbio_c({_quote(t.functor)},{args})"
        raise NotAsp(f"cannot encode {t!r}")

    def value(self, v: Value) -> str:
        return self.term(from_value(v))


def decode(sym) -> Value:
    """A clingo symbol back as an IR value."""
    import clingo

    if sym.type == clingo.SymbolType.Number:
        return sym.number
    if sym.type == clingo.SymbolType.String:
        return sym.string
    name, args = sym.name, sym.arguments
    if name == "symbio_a":
        return args[0].string
    if name == "symbio_f":
        return float(args[0].string)
    if name == "symbio_i":
        return int(args[0].string)
    if name == "symbio_s":
        return args[0].string
    if name == "symbio_c":
        return Compound(args[0].string, tuple(decode(a) for a in args[1:]))
    if not args:
        return name
    return Compound(name, tuple(decode(a) for a in args))


# --- paths ------------------------------------------------------------------------------


def paths(body: Body) -> list[tuple]:
    """The disjunctive paths of a body: literals and ("choice", i) markers, in order."""
    out: list[tuple] = [()]
    for lit in body:
        if isinstance(lit, Disj):
            new = []
            for prefix in out:
                for i, alt in enumerate(lit.alternatives):
                    for p in paths(alt):
                        new.append(prefix + (("choice", i),) + p)
            out = new
        else:
            out = [p + (lit,) for p in out]
    return out


def _positive_vars(t: Term, out: dict) -> None:
    """Variables of ``t`` outside negations, findall and forall."""
    stack = [t]
    while stack:
        x = stack.pop()
        if isinstance(x, Var):
            out.setdefault(x.name, None)
        elif isinstance(x, Struct):
            if x.functor in ("\\+", "not") and len(x.args) == 1:
                continue
            if x.functor in ("findall", "aggregate_all") and len(x.args) == 3:
                stack.append(x.args[2])
                continue
            if x.functor == "forall" and len(x.args) == 2:
                continue
            stack.extend(reversed(x.args))


def rule_variables(rule: TimedRule, path: tuple) -> list[str]:
    names: dict = {}
    _positive_vars(rule.head, names)
    if rule.dist is not None:
        _positive_vars(rule.dist, names)
    for item in path:
        if isinstance(item, StaticGoal):
            _positive_vars(item.goal, names)
        elif isinstance(item, ValueTest):
            _positive_vars(item.var, names)
            _positive_vars(item.value, names)
        elif isinstance(item, ActionTest):
            _positive_vars(item.action, names)
        elif isinstance(item, ObsTest):
            _positive_vars(item.key, names)
            _positive_vars(item.value, names)
    return list(names)


# --- the static program -------------------------------------------------------------------

_COMPARE = {"<": "<", ">": ">", "=<": "<=", ">=": ">=", "=:=": "=", "=\\=": "!="}
_ARITH = {"+": "+", "-": "-", "*": "*", "//": "/", "rem": "\\", "**": "**"}

# An arithmetic goal is encoded with guards: conditions on its operands under
# which clingo's 32-bit result is the exact one (operands are integers, no
# operation leaves [-2**31, 2**31 - 1], no division by zero). The rule keeps
# the guards, so clingo never derives a wrapped value; for each guard a check
# rule over the literals before the goal derives symbio_overflow(K) where the
# guard fails, and then the domain is grounded in Python (see Inexact).
Guard = tuple[list[str], list[str]]   # (literals that hold when exact, one failing literal per check rule)
Bounded = tuple[str, int, int]        # ASP text of an expression, bounds of its exact value


@dataclass
class Prefix:
    """What precedes a goal in its ASP rule: the body literals, the Prolog goals and the
    variables that value and action tests bind; check rules of the goal go to ``sink``."""

    lits: list[str]
    goals: list[Term]
    bound: set
    sink: list[str]


def _restrict(t: Term, a: Bounded, lo: int, hi: int, guards: list[Guard]) -> Bounded:
    """``a`` guarded to lie in [lo, hi]."""
    x, alo, ahi = a
    if alo >= lo and ahi <= hi:
        return a
    if alo == ahi or max(alo, lo) > min(ahi, hi):
        raise NotAsp(f"the integer arithmetic of {to_text(t)} leaves clingo's 32-bit integers")
    ok, fail = [], []
    if alo < lo:
        ok.append(f"{x} >= {lo}")
        fail.append(f"{x} < {lo}")
    if ahi > hi:
        ok.append(f"{x} <= {hi}")
        fail.append(f"{x} > {hi}")
    guards.append((ok, fail))
    return x, max(alo, lo), min(ahi, hi)


def _nonzero(t: Term, b: Bounded, guards: list[Guard]) -> None:
    x, lo, hi = b
    if lo == hi == 0:
        raise NotAsp(f"{to_text(t)} divides by zero")
    if lo <= 0 <= hi:
        guards.append(([f"{x} != 0"], [f"{x} = 0"]))


def _times_range(c: int) -> tuple[int, int]:
    """The x with x * c in clingo's integers (c != 0)."""
    if c > 0:
        return -((-_INT_MIN) // c), _INT_MAX // c
    return -((-_INT_MAX) // c), _INT_MIN // c


def _root(e: int) -> int:
    """The largest r >= 1 with r ** e <= 2**31 - 1 (e >= 2)."""
    if e > 31:
        return 1
    r = int(round(_INT_MAX ** (1.0 / e)))
    while r ** e > _INT_MAX:
        r -= 1
    while (r + 1) ** e <= _INT_MAX:
        r += 1
    return r


def _binary(t: Term, a: Bounded, b: Bounded, guards: list[Guard]) -> Bounded:
    """``a op b`` for the functor of ``t``, operands guarded so that clingo computes it exactly."""
    op = t.functor
    const_a, const_b = a[1] == a[2], b[1] == b[2]
    if op == "+":
        if a[1] + b[1] < _INT_MIN or a[2] + b[2] > _INT_MAX:
            if const_b:
                a = _restrict(t, a, _INT_MIN - b[1], _INT_MAX - b[1], guards)
            elif const_a:
                b = _restrict(t, b, _INT_MIN - a[1], _INT_MAX - a[1], guards)
            else:
                a = _restrict(t, a, -_HALF, _HALF - 1, guards)
                b = _restrict(t, b, -_HALF, _HALF - 1, guards)
        return f"({a[0]} + {b[0]})", a[1] + b[1], a[2] + b[2]
    if op == "-":
        if a[1] - b[2] < _INT_MIN or a[2] - b[1] > _INT_MAX:
            if const_b:
                a = _restrict(t, a, _INT_MIN + b[1], _INT_MAX + b[1], guards)
            elif const_a:
                b = _restrict(t, b, a[1] - _INT_MAX, a[1] - _INT_MIN, guards)
            else:
                a = _restrict(t, a, -_HALF, _HALF - 1, guards)
                b = _restrict(t, b, -_HALF, _HALF - 1, guards)
        return f"({a[0]} - {b[0]})", a[1] - b[2], a[2] - b[1]
    if op == "*":
        corners = [x * y for x in (a[1], a[2]) for y in (b[1], b[2])]
        if min(corners) < _INT_MIN or max(corners) > _INT_MAX:
            if const_b:
                a = _restrict(t, a, *_times_range(b[1]), guards)
            elif const_a:
                b = _restrict(t, b, *_times_range(a[1]), guards)
            else:
                a = _restrict(t, a, -_ROOT, _ROOT, guards)
                b = _restrict(t, b, -_ROOT, _ROOT, guards)
            corners = [x * y for x in (a[1], a[2]) for y in (b[1], b[2])]
        return f"({a[0]} * {b[0]})", min(corners), max(corners)
    if op in ("//", "rem"):
        _nonzero(t, b, guards)
        if a[1] == _INT_MIN and b[1] <= -1 <= b[2]:   # -2**31 / -1 traps in clingo
            a = _restrict(t, a, _INT_MIN + 1, a[2], guards)
        m = max(abs(a[1]), abs(a[2]))
        if op == "rem":
            m = min(m, max(abs(b[1]), abs(b[2])) - 1)
        return f"({a[0]} {_ARITH[op]} {b[0]})", -m, m
    if op == "**":
        if not const_b or b[1] < 0:
            raise NotAsp(f"{to_text(t)} has a variable or negative exponent")
        e = b[1]
        if e == 0:
            return "1", 1, 1
        if e >= 2:
            r = _root(e)
            a = _restrict(t, a, -r, r, guards)
        lo, hi = a[1], a[2]
        if e % 2:
            return f"({a[0]} ** {e})", lo ** e, hi ** e
        low = 0 if lo <= 0 <= hi else min(abs(lo), abs(hi)) ** e
        return f"({a[0]} ** {e})", low, max(abs(lo), abs(hi)) ** e
    raise NotAsp(f"the arithmetic of {to_text(t)} has no ASP translation")  # pragma: no cover


class StaticEncoder:
    """Encodes static goals; predicates ASP cannot express become Python facts."""

    def __init__(self, engine: Engine, floats: bool):
        self.engine = engine
        self.floats = floats  # a float occurs somewhere: no arithmetic in ASP
        self.rules: list[str] = []
        self.done: dict[str, bool] = {}  # indicator -> encoded (True) / failed (False)
        self.reasons: dict[str, str] = {}
        self._aux = 0
        self.sites: list[tuple] = []  # symbio_overflow(K): (location, text) of goal K

    def predicate(self, ind: str) -> None:
        """Make ``ind`` available in ASP (rules or facts), or raise NotAsp."""
        state = self.done.get(ind)
        if state is True:
            return
        if state is False:
            raise NotAsp(self.reasons[ind])
        self.done[ind] = True  # optimistic, for recursion
        clauses = self.engine.clauses.get(ind, [])
        saved = len(self.rules)
        known = set(self.done)
        try:
            for head, body in clauses:
                enc = TermEncoder()
                for alt in _static_alternatives(body):
                    lits = []
                    for i, goal in enumerate(alt):
                        lits.extend(self.goal(goal, enc, Prefix(list(lits), alt[:i], set(), self.rules)))
                    _check_safe(head, alt, self.engine)
                    head_s = enc.term(head)
                    self.rules.append(f"{head_s} :- {', '.join(lits)}." if lits else f"{head_s}.")
        except NotAsp as exc:
            del self.rules[saved:]
            # the predicates first encoded for this one lost their rules with it
            for other in set(self.done) - known:
                del self.done[other]
                self.reasons.pop(other, None)
            # the Python engine can still list the predicate's answers
            try:
                facts = self._facts(ind)
            except (NotAsp, GroundingError):
                self.done[ind] = False
                self.reasons[ind] = f"{ind}: {exc}"
                raise NotAsp(self.reasons[ind]) from None
            self.rules.extend(facts)

    def _facts(self, ind: str) -> list[str]:
        name, arity = ind.rsplit("/", 1)
        goal: Term = Struct(name, tuple(Var(f"_F{i}") for i in range(int(arity)))) if int(arity) else Atom(name)
        out = []
        enc = TermEncoder()
        for ans in self.engine.answers(goal, limit=200_000):
            from .prolog.engine import is_ground

            if not is_ground(ans, Env()):
                raise NotAsp(f"{ind} has non-ground answers")
            out.append(f"{enc.term(ans)}.")
        if not out:
            out.append(f"#defined {name}/{arity}.")
        return out

    def goal(self, goal: Term, enc: TermEncoder, prefix: Prefix) -> list[str]:
        """ASP body literals for one static goal, after ``prefix`` in its rule."""
        if isinstance(goal, Atom):
            if goal.name == "true":
                return []
            if goal.name in ("fail", "false"):
                return ["#false"]
            self._user(goal)
            return [enc.term(goal)]
        if not isinstance(goal, Struct):
            raise NotAsp("a variable as a goal")
        f, args = goal.functor, goal.args
        ind = goal.indicator
        if ind in ("\\+/1", "not/1"):
            inner = args[0]
            if isinstance(inner, Struct) and len(inner.args) == 2:
                flipped = {"=": "!=", "==": "!=", "\\=": "=", "\\==": "="}.get(inner.functor)
                if flipped:
                    return [f"{enc.term(inner.args[0])} {flipped} {enc.term(inner.args[1])}"]
            if isinstance(inner, (Atom, Struct)) and not _is_control(inner) and inner_ind(inner) not in self.engine.builtins:
                self._user(inner)
                return ["not " + enc.term(inner)]
            # not of a compound goal: an auxiliary predicate over its shared variables
            self._aux += 1
            aux = f"symbio_neg{self._aux}"
            shared = sorted({v for v in _vars(inner)})
            sub = TermEncoder()
            sub.var_names = dict(enc.var_names)
            lits = []
            alts = _static_alternatives(inner)
            head = f"{aux}({','.join(sub.var(v) for v in shared)})" if shared else aux
            for alt in alts:
                check_bound(list(alt), set(), set(shared), self.engine)
                lits = []
                for i, g in enumerate(alt):
                    lits.extend(self.goal(g, sub, Prefix(list(lits), alt[:i], set(), self.rules)))
                self.rules.append(f"{head} :- {', '.join(lits)}." if lits else f"{head}.")
            outer = f"{aux}({','.join(enc.var(v) for v in shared)})" if shared else aux
            return ["not " + outer]
        if ind in ("=/2", "==/2"):
            return [f"{enc.term(args[0])} = {enc.term(args[1])}"]
        if ind in ("\\=/2", "\\==/2", "dif/2"):
            return [f"{enc.term(args[0])} != {enc.term(args[1])}"]
        if f in _COMPARE and len(args) == 2:
            self._no_floats(goal)
            guards: list[Guard] = []
            left, right = self.arith(args[0], enc, guards)[0], self.arith(args[1], enc, guards)[0]
            return self._checked(goal, args, guards, prefix) + [f"{left} {_COMPARE[f]} {right}"]
        if ind == "is/2":
            self._no_floats(goal)
            guards = []
            value = self.arith(args[1], enc, guards)[0]
            return self._checked(goal, args[1:], guards, prefix) + [f"{enc.term(args[0])} = {value}"]
        if ind == "between/3":
            self._no_floats(goal)
            guards = []
            low, high = self.arith(args[0], enc, guards)[0], self.arith(args[1], enc, guards)[0]
            return self._checked(goal, args[:2], guards, prefix) + [f"{enc.term(args[2])} = {low}..{high}"]
        if ind in ("member/2", "memberchk/2"):
            items, tail = list_items(args[1])
            if not (isinstance(tail, Atom) and tail.name == "[]"):
                raise NotAsp("member/2 of a list that is not written out")
            if ind == "memberchk/2":
                raise NotAsp("memberchk/2 commits to the first match")
            if not items:
                return ["#false"]
            return [f"{enc.term(args[0])} = ({';'.join(enc.term(i) for i in items)})"]
        if _is_control(goal) or ind in self.engine.builtins:
            raise NotAsp(f"{ind} has no ASP translation")
        self._user(goal)
        return [enc.term(goal)]

    def _user(self, goal: Term) -> None:
        ind = inner_ind(goal)
        if ind not in self.engine.clauses:
            raise NotAsp(f"unknown predicate {ind}")
        self.predicate(ind)

    def arith(self, t: Term, enc: TermEncoder, guards: list[Guard]) -> Bounded:
        """An integer expression in ASP with bounds of its value; ``guards`` gets the
        conditions under which clingo computes it exactly."""
        if isinstance(t, Var):
            x = enc.term(t)
            # an integer (a float, a big integer or a name lies outside clingo's integers)
            guards.append(([f"{x} >= {_INT_MIN}", f"{x} <= {_INT_MAX}"], [f"{x} < {_INT_MIN}", f"{x} > {_INT_MAX}"]))
            return x, _INT_MIN, _INT_MAX
        if isinstance(t, Number):
            if isinstance(t.value, float) or abs(t.value) > _INT_LIMIT:
                raise NotAsp("a float or a big integer in arithmetic")
            return str(t.value), t.value, t.value
        if isinstance(t, Struct) and len(t.args) == 2 and t.functor in _ARITH:
            a = self.arith(t.args[0], enc, guards)
            return _binary(t, a, self.arith(t.args[1], enc, guards), guards)
        if isinstance(t, Struct) and len(t.args) == 1 and t.functor in ("-", "abs"):
            x, lo, hi = _restrict(t, self.arith(t.args[0], enc, guards), -_INT_MAX, _INT_MAX, guards)
            if t.functor == "-":
                return f"(-{x})", -hi, -lo
            return f"|{x}|", 0 if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi))
        raise NotAsp(f"the arithmetic of {t} has no ASP translation")

    def _checked(self, goal: Term, operands, guards: list[Guard], prefix: Prefix) -> list[str]:
        """The literals of ``guards``, with a check rule per failing case over ``prefix``."""
        if not guards:
            return []
        needed: set = set()
        for t in operands:
            needed |= set(_vars(t))
        try:
            check_bound(list(prefix.goals), set(prefix.bound), needed, self.engine)
        except NotAsp:
            raise NotAsp(f"the arithmetic of {to_text(goal)} reads a variable bound only after it") from None
        k = len(self.sites)
        self.sites.append((location(goal), to_text(goal)))
        ok: dict[str, None] = {}
        fails: dict[str, None] = {}
        for lits, failing in guards:
            ok.update(dict.fromkeys(lits))
            fails.update(dict.fromkeys(failing))
        for fail in fails:
            prefix.sink.append(f"symbio_overflow({k}) :- {', '.join(prefix.lits + [fail])}.")
        return list(ok)

    def _no_floats(self, goal: Term) -> None:
        if self.floats:
            raise NotAsp("arithmetic in a program with floats (ASP has integers only)")


def inner_ind(t: Term) -> str:
    return f"{t.name}/0" if isinstance(t, Atom) else t.indicator


def _is_control(t: Term) -> bool:
    return isinstance(t, Struct) and t.indicator in {
        ",/2", ";/2", "->/2", "*->/2", "findall/3", "forall/2", "aggregate_all/3", "call/1", "once/1", "ignore/1",
    } or isinstance(t, Atom) and t.name == "!"


def _vars(t: Term) -> list[str]:
    out: dict = {}
    stack = [t]
    while stack:
        x = stack.pop()
        if isinstance(x, Var):
            out.setdefault(x.name, None)
        elif isinstance(x, Struct):
            stack.extend(x.args)
    return list(out)


def _static_alternatives(body: Term) -> list[list[Term]]:
    """The disjunctive alternatives of a static body (``;`` split, ``,`` flattened)."""
    if isinstance(body, Struct) and body.functor == "," and len(body.args) == 2:
        return [a + b for a in _static_alternatives(body.args[0]) for b in _static_alternatives(body.args[1])]
    if isinstance(body, Struct) and body.functor == ";" and len(body.args) == 2:
        if isinstance(body.args[0], Struct) and body.args[0].functor in ("->", "*->"):
            raise NotAsp("if-then-else")
        return _static_alternatives(body.args[0]) + _static_alternatives(body.args[1])
    if isinstance(body, Struct) and body.functor in ("->", "*->"):
        raise NotAsp("if-then-else")
    if isinstance(body, Atom) and body.name == "!":
        raise NotAsp("a cut")
    return [[body]]


def _binds(goal: Term, bound: set, engine: Engine) -> bool:
    """Add what ``goal`` binds in ASP to ``bound``; True when something changed."""
    before = len(bound)
    if isinstance(goal, Atom):
        return False
    if not isinstance(goal, Struct):
        return False
    ind, args = goal.indicator, goal.args
    vs = lambda t: set(_vars(t))  # noqa: E731
    if ind == "=/2":   # (==/2 is a test: it binds nothing)
        if vs(args[0]) <= bound:
            bound |= vs(args[1])
        elif vs(args[1]) <= bound:
            bound |= vs(args[0])
    elif ind == "is/2":
        if vs(args[1]) <= bound:
            bound |= vs(args[0])
    elif ind == "between/3":
        if vs(args[0]) | vs(args[1]) <= bound:
            bound |= vs(args[2])
    elif ind == "member/2":
        if vs(args[1]) <= bound:
            bound |= vs(args[0])
        elif vs(args[0]) <= bound:
            bound |= vs(args[1])
    elif ind in engine.clauses:
        bound |= vs(goal)
    return len(bound) != before


def check_bound(goals: list[Term], bound: set, needed: set, engine: Engine) -> None:
    """ASP safety: every needed variable, and every variable of a test, gets bound."""
    changed = True
    while changed:
        changed = False
        for g in goals:
            changed |= _binds(g, bound, engine)
    for g in goals:
        if isinstance(g, Struct) and g.indicator not in engine.clauses and not (
            g.indicator in ("=/2", "is/2", "between/3", "member/2")
        ):
            needed = needed | set(_vars(g))  # tests need all their variables bound
    missing = needed - bound
    if missing:
        name = sorted(missing)[0].split("#")[0].split("~")[0]
        raise NotAsp(f"the variable {name} is not bound the way ASP needs")


def _check_safe(head: Term, alt, engine: Engine) -> None:
    check_bound(list(alt), set(), set(_vars(head)), engine)


# --- the timed rules ------------------------------------------------------------------------


@dataclass
class _Encoded:
    rule_id: int
    path_id: int
    path: tuple
    variables: list[str]


class AspGrounder:
    """Grounds the ASP-expressible rules; ``python`` lists the others with reasons."""

    def __init__(self, engine: Engine, rules: list[TimedRule], floats: bool, python: dict[int, str] | None = None):
        """``python``: rules to leave to the Python grounder, with why (see :mod:`.budget`)."""
        self.engine = engine
        self.static = StaticEncoder(engine, floats)
        self.timed: list[str] = []
        self.encoded: dict[tuple[int, int], _Encoded] = {}
        self.python: dict[int, str] = {}
        self.asp_ids: list[int] = []
        self.wants: list = []  # (want id, value test) for the variables bodies test
        self.wanted: dict = {}
        self._rank_cache: dict[str, dict] = {}
        self._keys: dict = {}
        for rid, rule in enumerate(rules):
            if python and rid in python:
                self.python[rid] = python[rid]
                continue
            try:
                lines = self._encode_rule(rid, rule)
            except NotAsp as exc:
                self.python[rid] = str(exc)
                continue
            self.timed.extend(lines)
            self.asp_ids.append(rid)

    def _encode_rule(self, rid: int, rule: TimedRule) -> list[str]:
        lines = []
        for pid, path in enumerate(paths(rule.body)):
            enc = TermEncoder()
            lits = []
            prefix_goals, prefix_bound = [], set()
            for item in path:
                if isinstance(item, tuple):
                    continue
                if isinstance(item, StaticGoal):
                    prefix = Prefix(list(lits), list(prefix_goals), set(prefix_bound), lines)
                    lits.extend(self.static.goal(item.goal, enc, prefix))
                    prefix_goals.append(item.goal)
                elif isinstance(item, ValueTest):
                    self._want(item, list(lits), prefix_goals, prefix_bound, enc, lines)
                    lits.append(f"symbio_val({enc.term(item.var)},{enc.term(item.value)})")
                    prefix_bound |= set(_vars(item.var)) | set(_vars(item.value))
                elif isinstance(item, ActionTest):
                    lits.append(f"symbio_act({enc.term(item.action)})")
                    prefix_bound |= set(_vars(item.action))
                elif isinstance(item, ObsTest):
                    lits.append(f"symbio_obs({enc.term(item.key)},{enc.term(item.value)})")
                    prefix_bound |= set(_vars(item.key)) | set(_vars(item.value))
                elif isinstance(item, Negation):
                    continue  # relaxed
                elif isinstance(item, Wanted):
                    raise NotAsp("its head is bound by the bodies that read it")
            variables = rule_variables(rule, path)
            self._check_bound(rule, path, variables)
            tup = "(" + ",".join(enc.var(v) for v in variables) + ("," if len(variables) == 1 else "") + ")"
            inst = f"symbio_inst({rid},{pid},{tup})"
            body = ", ".join(lits)
            lines.append(f"{inst} :- {body}." if body else f"{inst}.")
            self.encoded[(rid, pid)] = _Encoded(rid, pid, path, variables)
            # what the instance makes reachable
            if rule.kind in (NEXT, STEP, PRIOR):
                for v in self._outcomes(rule.dist, enc):
                    lines.append(f"symbio_val({enc.term(rule.head)},{v}) :- {inst}.")
            elif rule.kind == ADM:
                lines.append(f"symbio_act({enc.term(rule.head)}) :- {inst}.")
        return lines

    def _want(self, test: ValueTest, lits, goals, bound, enc: TermEncoder, lines: list) -> None:
        """``symbio_want(k, X)``: the ground variables this value test would read."""
        needed = set(_vars(test.var))
        for g in goals:
            needed |= set(_vars(g))
        try:
            check_bound(list(goals), set(bound), needed, self.engine)
        except NotAsp:
            return  # the variable is not ground at this point: nothing to report
        k = len(self.wants)
        self.wants.append(test)
        body = ", ".join(lits)
        head = f"symbio_want({k},{enc.term(test.var)})"
        lines.append(f"{head} :- {body}." if body else f"{head}.")

    def _outcomes(self, dist: Term, enc: TermEncoder) -> list[str]:
        if isinstance(dist, Struct) and dist.functor == "val" and len(dist.args) == 1:
            return [enc.term(dist.args[0])]
        if isinstance(dist, Struct) and dist.functor in ("finite", "uniform") and len(dist.args) == 1:
            items, tail = list_items(dist.args[0])
            if not (isinstance(tail, Atom) and tail.name == "[]"):
                raise NotAsp("a distribution over a list computed by the body")
            out = []
            for item in items:
                if dist.functor == "finite":
                    if not (isinstance(item, Struct) and item.functor == ":" and len(item.args) == 2):
                        raise NotAsp("a finite/1 item that is not Weight:Value")
                    if isinstance(item.args[0], Number) and item.args[0].value == 0:
                        continue
                    item = item.args[1]
                out.append(enc.term(item))
            return out
        if isinstance(dist, Struct) and dist.functor in ("bool", "bernoulli"):
            return ["true", "false"]
        raise NotAsp("a distribution ASP cannot list")

    def _check_bound(self, rule: TimedRule, path: tuple, variables: list[str]) -> None:
        bound: set = set()
        goals = []
        for item in path:
            if isinstance(item, StaticGoal):
                goals.append(item.goal)
            elif isinstance(item, ValueTest):
                bound |= set(_vars(item.var)) | set(_vars(item.value))
            elif isinstance(item, ActionTest):
                bound |= set(_vars(item.action))
            elif isinstance(item, ObsTest):
                bound |= set(_vars(item.key)) | set(_vars(item.value))
        check_bound(goals, bound, set(variables), self.engine)

    # -- solving -------------------------------------------------------------------

    def program(self, reach: Reach) -> str:
        enc = TermEncoder()
        facts = []
        for var, values in reach.values.items():
            for v in values:
                facts.append(f"symbio_val({enc.value(var)},{enc.value(v)}).")
        for a in reach.actions:
            facts.append(f"symbio_act({enc.value(a)}).")
        for k, v in reach.observations:
            facts.append(f"symbio_obs({enc.value(k)},{enc.value(v)}).")
        decl = ["#defined symbio_val/2.", "#defined symbio_act/1.", "#defined symbio_obs/2.",
                "#defined symbio_inst/3.", "#defined symbio_want/2.", "#defined symbio_overflow/1."]
        return "\n".join(decl + self.static.rules + facts + self.timed) + "\n"

    def solve(self, rules: list[TimedRule], rule_ids, reach: Reach, py, guard=None) -> dict[int, list[Instance]]:
        """The instances of the rules ``rule_ids``, by rule, at the fixpoint over ``reach``
        (which gets the values and actions they reach); ``guard`` checks the budget."""
        import clingo

        text = self.program(reach)
        messages: list[str] = []
        ctl = clingo.Control(["--warn=none"], logger=lambda code, msg: messages.append(msg), message_limit=5)
        try:
            ctl.add("base", [], text)
            ctl.ground([("base", [])])
        except RuntimeError as exc:
            detail = "; ".join(m.strip() for m in messages) or str(exc)
            raise GroundingError(f"clingo could not ground the domain's ASP translation: {detail}") from None
        inexact = sorted(a.symbol.arguments[0].number for a in ctl.symbolic_atoms.by_signature("symbio_overflow", 1))
        if inexact:
            loc, text = self.static.sites[inexact[0]]
            raise Inexact(f"{text} needs integers beyond clingo's 32 bits (or a non-integer operand)", loc)
        found: dict[int, list[Instance]] = {rid: [] for rid in rule_ids}
        if guard is not None:
            self._check_instances(ctl, rules, guard)
        for atom in ctl.symbolic_atoms.by_signature("symbio_val", 2):
            var = decode(atom.symbol.arguments[0])
            if guard is not None and var not in reach.values:
                guard.new_variable(var, self._rule_for(rules, rule_ids, var))
            value = decode(atom.symbol.arguments[1])
            if reach.add_value(var, value) and guard is not None and guard.exceeds(value, len(reach.values[var])):
                guard.value_added(var, value, len(reach.values[var]),
                                  self._rule_for(rules, rule_ids, var, ctl, value))
        for atom in ctl.symbolic_atoms.by_signature("symbio_act", 1):
            action = decode(atom.symbol.arguments[0])
            if reach.add_action(action) and guard is not None and len(reach.actions) > guard.budget.max_values:
                guard.actions_added(action, len(reach.actions),
                                    next(rules[r] for r in rule_ids if rules[r].kind == ADM))
        for atom in ctl.symbolic_atoms.by_signature("symbio_want", 2):
            k, var = atom.symbol.arguments
            self.wanted.setdefault(decode(var), self.wants[k.number].loc)
        cache: dict = {}

        def dec(sym):
            v = cache.get(sym)
            if v is None:
                v = cache[sym] = decode(sym)
            return v

        paths_cache = {}
        for atom in ctl.symbolic_atoms.by_signature("symbio_inst", 3):
            rid, pid, tup = atom.symbol.arguments
            key = (rid.number, pid.number)
            info = self.encoded[key]
            path = paths_cache.get(key)
            if path is None:
                path = paths_cache[key] = tuple(item for item in info.path if not isinstance(item, tuple))
            values = dict(zip(info.variables, (dec(x) for x in tup.arguments)))
            env = Env({name: from_value(v) for name, v in values.items()})
            inst = Instance(rules[rid.number], env, path, (), values)
            try:
                rank = self.rank(info.path, inst, reach)
            except GroundingError as exc:   # a non-ground answer: Prolog's order is Python's to find
                raise Inexact(f"the Prolog order of this clause's solutions is not clingo's ({exc.message})",
                              inst.rule.loc) from None
            found[rid.number].append((rank, inst))
        found = {
            rid: [Instance(i.rule, i.env, i.path, r, i.values) for r, i in sorted(pairs, key=lambda x: x[0])]
            for rid, pairs in found.items()
        }
        for insts in found.values():
            insts.sort(key=lambda i: i.rank)
        return found

    def _check_instances(self, ctl, rules, guard) -> None:
        """A LimitError at the clause with the most instances when all of them pass the budget."""
        counts: dict[int, int] = {}
        for atom in ctl.symbolic_atoms.by_signature("symbio_inst", 3):
            rid = atom.symbol.arguments[0].number
            counts[rid] = counts.get(rid, 0) + 1
        total = sum(counts.values())
        if total > guard.budget.max_instances:
            guard.instances(total, rules[max(counts, key=lambda r: (counts[r], -r))])

    def _rule_for(self, rules, rule_ids, var: Value, ctl=None, value=None) -> TimedRule:
        """The first of ``rule_ids`` with a ground instance that gives ``var`` the ``value``
        (else the first whose head may be ``var``): the clause that adds it."""
        from .ground import head_value, outcome_values
        from .prolog.engine import unify

        term = from_value(var)
        candidates = [rid for rid in rule_ids
                      if rules[rid].kind in (NEXT, STEP, PRIOR) and unify(rules[rid].head, term, Env())]
        if ctl is not None:
            for atom in ctl.symbolic_atoms.by_signature("symbio_inst", 3):
                rid, pid, tup = atom.symbol.arguments
                if rid.number not in candidates:
                    continue
                info = self.encoded[(rid.number, pid.number)]
                values = dict(zip(info.variables, (decode(x) for x in tup.arguments)))
                inst = Instance(rules[rid.number], Env({n: from_value(v) for n, v in values.items()}), (), (), values)
                if head_value(inst) == var and value in outcome_values(inst):
                    return rules[rid.number]
        return rules[candidates[0] if candidates else rule_ids[0]]

    # -- ranks: Prolog's order of the instances -----------------------------------------

    def rank(self, path: tuple, inst: Instance, reach: Reach) -> tuple:
        out = []
        key = self._sort_key
        for item in path:
            if isinstance(item, tuple):
                out.append(item[1])
            elif isinstance(item, StaticGoal):
                out.append(self._static_rank(inst.resolve(item.goal), inst.env))
            elif isinstance(item, ValueTest):
                out.append((key(inst.value_of(item.var)), key(inst.value_of(item.value))))
            elif isinstance(item, ActionTest):
                out.append(key(inst.value_of(item.action)))
            elif isinstance(item, ObsTest):
                pair = (inst.value_of(item.key), inst.value_of(item.value))
                out.append(reach.observations.index(pair) if pair in reach.observations else 0)
            else:
                out.append(0)
        return tuple(out)

    def _sort_key(self, v: Value):
        k = self._keys.get(v)
        if k is None:
            k = self._keys[v] = sort_key(v)
        return k

    def _static_rank(self, goal: Term, env: Env):
        if isinstance(goal, Struct):
            ind = goal.indicator
            if ind == "member/2":
                items, _ = list_items(goal.args[1])
                x = to_value(goal.args[0])
                for i, item in enumerate(items):
                    if to_value(item) == x:
                        return i
                return 0
            if ind == "between/3":
                return to_value(goal.args[2]) - to_value(goal.args[0])
        ind = inner_ind(goal) if isinstance(goal, (Atom, Struct)) else None
        if ind is None or ind not in self.engine.clauses:
            return 0
        table = self._rank_cache.get(ind)
        if table is None:
            name, arity = ind.rsplit("/", 1)
            general: Term = Struct(name, tuple(Var(f"_R{i}") for i in range(int(arity)))) if int(arity) else Atom(name)
            table = {}
            for i, ans in enumerate(self.engine.answers(general, limit=200_000)):
                table.setdefault(to_value(ans), i)
            self._rank_cache[ind] = table
        return table.get(to_value(goal), 0)
