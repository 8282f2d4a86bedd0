"""The lazy path's evaluator: one step of a DDC program, top-down on a concrete state.

A :class:`World` is one evaluation of step t -> t+1 from a state (a dict
from ground variables to values; a variable not in it is undefined) under
one action. Bodies are solved in Prolog's order by symbio's engine (static
goals) and by this module (the timed literals): ``x:t ~= V`` reads the state,
or samples the per-step variable ``x`` the first time a body asks for it;
``x:t+1 ~= V`` decides ``x`` at t+1 first (its first matching rule, else its
default: kept, undefined or a declared value), memoised for the world, so
every reader sees one value. HYPE's meaning, as the lowering has it:

* the first matching clause of a variable decides it (clause order, then the
  order of a body's solutions); shifted per-step rules come after its own;
* a variable no rule defines at t+1 keeps its value (a generated frame
  axiom), or is absent (undefined: every test on it fails, ``\\+`` holds);
* at the real step (``root``): observations are known, there is no previous
  state and no action; priors come after a variable's own t+1 rules.

Random choices go through a *chooser*: :class:`Sampler` draws from a
generator; :class:`Replay` walks the tree of finite choices (its
``stack``), so a caller can enumerate every outcome with its probability
(:func:`enumerate_worlds`). With ``given`` next values the world computes
p(given | s, a) instead of choosing them (``weight``).
"""

from __future__ import annotations

from ....errors import GroundingError, Location, ModelError
from ...ir.model import DefaultKind
from ...ir.values import is_numeric, sort_key
from ..prolog.bridge import from_value, to_value
from ..prolog.engine import Env, is_ground, unify
from ..prolog.terms import Var, indicator, to_text
from ..rules import T, ActionTest, Disj, Negation, ObsTest, StaticGoal, ValueTest, Wanted
from .dists import make
from .spec import LazySpec, value_indicator


class _Mark:
    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return self.name


ABSENT = _Mark("undefined")   # a variable without a value
_BUSY = _Mark("busy")         # being decided (a read of it now is a cycle)
MAX_REUSE = 64                # recorded evaluations per rule and step
_DEFERRED = _Mark("deferred")  # drawn only if something reads it (see World.expand)


class NotEnumerable(Exception):
    """A choice has no finite outcomes (a continuous distribution), or too many worlds."""


class Sampler:
    """Draws every choice from ``rng``."""

    def __init__(self, rng):
        self.rng = rng
        self.prob = 1.0

    def pick(self, dist):
        return dist.sample(self.rng)


class Replay:
    """Follows the choices of ``stack`` (``[index, count]`` per choice point), extending it
    with first choices; ``prob`` is the probability of the choices made."""

    def __init__(self, stack: list):
        self.stack = stack
        self.pos = 0
        self.prob = 1.0

    def pick(self, dist):
        if not dist.finite:
            raise NotEnumerable
        pairs = dist.pairs
        if len(pairs) == 1:
            return pairs[0][1]
        if self.pos < len(self.stack):
            k = self.stack[self.pos][0]
        else:
            k = 0
            self.stack.append([0, len(pairs)])
        self.pos += 1
        p, v = pairs[k]
        self.prob *= p
        return v


def advance(stack: list) -> bool:
    """The next branch of a choice tree after the one ``stack`` followed; False when done."""
    while stack and stack[-1][0] + 1 >= stack[-1][1]:
        stack.pop()
    if not stack:
        return False
    stack[-1][0] += 1
    return True


def enumerate_worlds(run, cap: int):
    """``(prob, run(chooser))`` for every branch of the finite choices ``run`` makes.

    NotEnumerable past ``cap`` branches, or when a choice is continuous.
    """
    stack: list = []
    out = []
    while True:
        chooser = Replay(stack)
        result = run(chooser)
        out.append((chooser.prob, result))
        if not advance(stack):
            return out
        if len(out) >= cap:
            raise NotEnumerable


class World:
    """One evaluation of a step (see the module docstring)."""

    def __init__(self, spec: LazySpec, state: dict | None, action, chooser, *, root: bool = False,
                 given: dict | None = None, terminal: bool = False, shared: dict | None = None,
                 defer: bool = False):
        self.spec = spec
        self.engine = spec.engine
        self.state = state or {}
        self.action = None if action is None else from_value(action)
        self.chooser = chooser
        self.root = root
        self.given = given
        self.terminal = terminal      # the terminal reward: no action, no step t+1
        self.next: dict = {}
        self.interm: dict = {}
        self.weight = 1.0
        self.shared = shared
        self.defer = defer    # leave finite choices no one reads to expand (enumerating a row)
        self.deferred: dict = {}
        self._rec = None  # the reads of the rule being solved (see all_next)
        self._open = False  # ... and whether it read an open pattern (then its record cannot vouch)
        self._terms: dict = {}

    def term(self, v):
        t = self._terms.get(v)
        if t is None:
            t = self._terms[v] = from_value(v)
        return t

    # --- deciding variables --------------------------------------------------------

    def decide_next(self, var, loc: Location | None = None):
        """The value of ``var`` at t+1 (ABSENT when undefined), decided once."""
        got = self.next.get(var)
        if got is not None:
            if got is _DEFERRED:   # read after all: the choice is made now
                got = self.next[var] = self.chooser.pick(self.deferred.pop(var))
                return got
            if got is _BUSY:
                raise GroundingError(f"{to_text(self.term(var))}:t+1 reads its own value of the same step"
                                     " (a cycle; HYPE's Prolog would loop on it)", loc)
            return got
        self.next[var] = _BUSY
        rules = (self.spec.root_rules if self.root else self.spec.next_rules).get(value_indicator(var), ())
        value = self._first_match(var, rules, interm=False)
        self.next[var] = value
        return value

    def decide_interm(self, var, loc: Location | None = None):
        """The value of the per-step variable ``var`` of step t, sampled when first read."""
        got = self.interm.get(var)
        if got is not None:
            if got is _BUSY:
                raise GroundingError(f"{to_text(self.term(var))}:t reads its own value (a cycle)", loc)
            return got
        if self.terminal or self.action is None:
            return ABSENT   # no action: the step's per-step variables are undefined
        self.interm[var] = _BUSY
        value = self._first_match(var, self.spec.step_rules.get(value_indicator(var), ()), interm=True)
        self.interm[var] = value
        return value

    def _first_match(self, var, rules, interm: bool):
        t = self.term(var)
        for rule in rules:
            env = Env()
            if not unify(rule.head, t, env):
                continue
            for _ in self.solve(rule.body, env):
                dist = make(env.resolve(rule.dist), rule)
                return self._draw(var, dist, interm)
        return self._default(var, interm)

    def _draw(self, var, dist, interm: bool):
        if self.given is not None and not interm:
            value = self.given.get(var, ABSENT)
            if value is ABSENT:
                self.weight = 0.0
                return ABSENT
            self.weight *= dist.density(value)
            return value
        return self.chooser.pick(dist)

    def _default(self, var, interm: bool):
        if self.root:
            value = ABSENT   # the real step: what no rule sets is undefined
        else:
            d = self.spec.default(var, interm)
            if d.kind is DefaultKind.PERSIST:
                value = self.state.get(var, ABSENT)
            elif d.kind is DefaultKind.VALUE:
                value = d.value
            elif d.kind is DefaultKind.UNDEF:
                value = ABSENT
            else:
                raise ModelError(f"no rule decides {to_text(self.term(var))} here", d.source)
        if self.given is not None and not interm:
            if self.given.get(var, ABSENT) != value:
                self.weight = 0.0
        return value

    def all_next(self) -> dict:
        """Every variable at t+1 (the successor state), each decided by its first matching rule.

        The rules run in first-match order, so the first solution that names a
        variable not decided yet is that variable's first match. A rule whose
        body reads the same values in two worlds of a step gives the same
        solutions in both: with ``shared`` (one dict per step) each rule's
        evaluations are kept with the values they read, and reused where those
        values are read again.
        """
        shared = self.shared
        for rule in (self.spec.root_order if self.root else self.spec.next_order):
            entries = shared.setdefault(id(rule), []) if shared is not None else None
            found = self._reuse(entries) if entries else None
            if found is None:
                self._rec = reads = []
                self._open = False
                found = []
                env = Env()
                for _ in self.solve(rule.body, env):
                    head = env.resolve(rule.head)
                    if not is_ground(head, env):
                        raise GroundingError(f"the head {to_text(head)} is not ground after the body"
                                             " (a variable the body never binds)", rule.loc)
                    var = to_value(head)
                    found.append((var, env.resolve(rule.dist)))
                    if var not in self.next:
                        self._rec = None
                        self._first(var, make(found[-1][1], rule))
                        self._rec = reads
                self._rec = None
                if entries is not None and not self._open and len(entries) < MAX_REUSE:
                    entries.append((tuple(reads), found))
                continue
            for var, dist in found:
                if var not in self.next:
                    self._first(var, make(dist, rule))
        if not self.root:
            # every rule ran with its head open: a variable none of them named has no match
            # here (binding the head first would only filter the same solutions)
            for var in self.state:
                if var not in self.next:
                    self.next[var] = self._default(var, interm=False)
        if self.given is not None:
            for var in self.given:
                if var not in self.next:
                    self.weight = 0.0   # no rule and no frame axiom gives it a value
        return {v: x for v, x in self.next.items() if x is not ABSENT and x is not _DEFERRED}

    def _first(self, var, dist) -> None:
        """``var``'s first match gives ``dist``: its value, or (``defer``) a choice left for later.

        A continuous choice is deferred too: a step whose continuous values no
        rule of it reads factorises into its finite branches times one density
        per such variable (:meth:`continuous`); one that reads it draws it then,
        which a :class:`Replay` refuses (NotEnumerable), as before.
        """
        if self.defer and (not dist.finite or len(dist.pairs) > 1):
            self.next[var] = _DEFERRED
            self.deferred[var] = dist
        else:
            self.next[var] = self._draw(var, dist, interm=False)

    def expand(self) -> list:
        """The successors of this world: (probability, assignment) over the finite choices no one read.

        Each such variable's value was left undrawn (nothing in the step depends
        on it), so they combine independently, with no evaluation again. The
        continuous ones no one read are left out (see :meth:`continuous`).
        """
        base = {v: x for v, x in self.next.items() if x is not ABSENT and x is not _DEFERRED}
        out = [(1.0, base)]
        for var, dist in self.deferred.items():
            if dist.finite:
                out = [(p * q, {**a, var: v}) for p, a in out for q, v in dist.pairs]
        return out

    def continuous(self) -> tuple:
        """``(variable, distribution)`` of the continuous choices no one read, in the standard order."""
        return tuple(sorted(((v, d) for v, d in self.deferred.items() if not d.finite),
                            key=lambda vd: sort_key(vd[0])))

    # --- what a body reads --------------------------------------------------------

    def _reuse(self, entries):
        """The solutions an earlier world of this step found for a rule, when every value that
        rule's body read has the same value here (read again in the same order), else None."""
        for reads, found in entries:
            for var, time, seen in reads:
                now = self.read(var, time, None)
                if now is not seen and (type(now) is not type(seen) or now != seen):
                    break
            else:
                return found
        return None

    def read(self, var, time: str, loc):
        rec = self._rec
        if rec is not None:
            self._rec = None
            value = self._read(var, time, loc)
            self._rec = rec
            rec.append((var, time, value))
            return value
        return self._read(var, time, loc)

    def _read(self, var, time: str, loc):
        if time == T:
            if self.root:
                return ABSENT   # the real step has no previous state
            if self.spec.is_interm(var):
                return self.decide_interm(var, loc)
            return self.state.get(var, ABSENT)
        if self.terminal:
            return ABSENT
        if self.spec.is_interm(var):
            raise GroundingError(f"{to_text(self.term(var))}:t+1 is read, but it is a per-step variable of step t",
                                 loc)
        return self.decide_next(var, loc)

    def candidates(self, pattern, time: str) -> list:
        """The ground variables an open test ``pattern:time ~= V`` may read, in the standard order."""
        found: dict = {}
        interm = indicator(pattern) in self.spec.program.interm if not isinstance(pattern, Var) else False
        if time == T and not interm:
            pool = list(self.state)
        else:
            pool = list(self.state) if time != T else []
            table = self.spec.step_rules if interm else (self.spec.root_rules if self.root else self.spec.next_rules)
            groups = table.values() if isinstance(pattern, Var) else [table.get(indicator(pattern), ())]
            for rules in groups:
                for rule in rules:
                    env = Env()
                    if not unify(rule.head, pattern, env):
                        continue
                    for _ in self.solve(rule.body, env):
                        head = env.resolve(rule.head)
                        if is_ground(head, env):
                            pool.append(to_value(head))
        for var in pool:
            if unify(pattern, self.term(var), Env()):
                found.setdefault(var, None)
        return sorted(found, key=sort_key)

    def solve(self, body, env: Env):
        """Solve ``body`` (normal-form literals) in Prolog's order; ``env`` is live."""
        if not body:
            yield None
            return
        lit, rest = body[0], body[1:]
        if isinstance(lit, StaticGoal):
            goal = env.resolve(lit.goal)
            for answer in self.spec.answers(goal):
                mark = env.mark()
                if unify(goal, answer, env):
                    yield from self.solve(rest, env)
                env.undo(mark)
        elif isinstance(lit, ValueTest):
            var_t = env.resolve(lit.var)
            if is_ground(var_t, env):
                var = to_value(var_t)
                self.spec.asked.add(var)
                value = self.read(var, lit.time, lit.loc)
                if value is ABSENT:
                    return
                mark = env.mark()
                if unify(lit.value, self.term(value), env):
                    yield from self.solve(rest, env)
                env.undo(mark)
                return
            self._open = True   # which variables it reads depends on more than values
            for var in self.candidates(var_t, lit.time):
                value = self.read(var, lit.time, lit.loc)
                if value is ABSENT:
                    continue
                mark = env.mark()
                if unify(lit.var, self.term(var), env) and unify(lit.value, self.term(value), env):
                    yield from self.solve(rest, env)
                env.undo(mark)
        elif isinstance(lit, ActionTest):
            if self.action is None or self.root:
                return
            mark = env.mark()
            if unify(lit.action, self.action, env):
                yield from self.solve(rest, env)
            env.undo(mark)
        elif isinstance(lit, ObsTest):
            if not self.root:
                return
            for key, value in self.spec.observations:
                mark = env.mark()
                if unify(lit.key, key, env) and unify(lit.value, value, env):
                    yield from self.solve(rest, env)
                env.undo(mark)
        elif isinstance(lit, Negation):
            mark = env.mark()
            found = False
            for _ in self.solve(lit.body, env):
                found = True
                break
            env.undo(mark)
            if not found:
                yield from self.solve(rest, env)
        elif isinstance(lit, Disj):
            for alt in lit.alternatives:
                yield from self.solve(alt + rest, env)
        elif isinstance(lit, Wanted):
            var_t = env.resolve(lit.var)
            if is_ground(var_t, env):
                yield from self.solve(rest, env)
                return
            self._open = True
            for var in sorted(self.spec.asked, key=sort_key):
                mark = env.mark()
                if unify(lit.var, self.term(var), env):
                    yield from self.solve(rest, env)
                env.undo(mark)
        else:  # pragma: no cover - inlining removed TimedCalls
            raise GroundingError(f"internal: unexpected literal {lit!r}", lit.loc)

    # --- actions, stop, reward --------------------------------------------------------

    def actions(self) -> list:
        """The admissible actions in first-match order (adm clauses, then solutions)."""
        out: dict = {}
        for rule in self.spec.adm:
            env = Env()
            for _ in self.solve(rule.body, env):
                head = env.resolve(rule.head)
                if not is_ground(head, env):
                    raise GroundingError(f"the action {to_text(head)} is not ground after the adm body", rule.loc)
                out.setdefault(to_value(head), None)
        return list(out)

    def stopped(self) -> bool:
        for rule in self.spec.stop:
            for _ in self.solve(rule.body, Env()):
                return True
        return False

    def reward(self) -> float:
        """The step's reward: the first matching reward clause (HYPE), or the sum of all (additive)."""
        total = 0.0
        for rule in self.spec.reward:
            env = Env()
            for _ in self.solve(rule.body, env):
                value = to_value(env.resolve(rule.head))
                if not is_numeric(value) or isinstance(value, bool):
                    raise GroundingError(f"the reward {to_text(self.term(value))} is not a number", rule.loc)
                if not self.spec.reward_additive:
                    return float(value)
                total += float(value)
        return total
