"""One step of the model, evaluated rule by rule, with what every rule did recorded.

The flat builder and the sampler need only each variable's first matching
rule; the lint needs every rule's condition on every branch: which rules
matched, which one decided (the first match), where two matching rules give
different distributions, where no rule matched a variable that then drops
out, where probabilities do not sum to one. :class:`Coverage` holds those
facts, each with the first (state, action) pair that showed it;
:meth:`Stepper.expand` evaluates one action on a batch of states, every
branch of every variable (or one sampled outcome per row), and returns the
successors.

Rules are named by a key ``(layer, variable index, rule index)``, layer one
of ``"interm"``, ``"next"``, ``"reward"``, ``"terminal"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ir.expr import FALSE
from ..ir.model import DefaultKind, Model, RewardMode
from ..ir.values import is_numeric
from ..mdp.evaluate import Batch, Compiler, Tables, full
from ..mdp.simplify import Specializer
from .conditions import Plan, action_tests, admits, is_frame_rule, lookup_tests, value_indices

MAX_BRANCHES = 1 << 20  # branches of one batch at most; beyond, one outcome per row is sampled
PROB_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Example:
    """A concrete (state, action) pair: the state as value indices, the action's index (None: no action)."""

    state: tuple[int, ...]
    action: int | None


@dataclass
class Coverage:
    """What the rules did over the pairs evaluated so far (first example of each fact)."""

    evaluated: dict = field(default_factory=dict)    # rule key -> Example where its condition was tested
    matched: dict = field(default_factory=dict)      # rule key -> Example where its condition held
    fired: dict = field(default_factory=dict)        # rule key -> Example where it decided (first match)
    overlaps: dict = field(default_factory=dict)     # (earlier key, later key) -> Example
    gaps: dict = field(default_factory=dict)         # (layer, variable index) -> Example
    prob_sums: dict = field(default_factory=dict)    # rule key -> (sum, Example)
    applicable: dict = field(default_factory=dict)   # action index -> Example (a state where it applies)
    terminal: Example | None = None                  # a reachable terminal state
    invariants: dict = field(default_factory=dict)   # invariant index -> Example of a violating state
    states: int = 0
    pairs: int = 0
    sampled_branches: bool = False

    def note(self, table: dict, key, cur: np.ndarray, rows: np.ndarray, action: int | None) -> None:
        if key not in table and rows.size:
            table[key] = Example(tuple(int(x) for x in cur[int(rows[0])]), action)


def reward_key_layer(model: Model) -> str:
    """DDC pays its stop reward with the reward clauses: the same terms, the same keys."""
    return "reward" if model.terminal_reward == model.reward else "terminal"


class Stepper:
    """Evaluates one step of ``model`` on batches of states, recording into a :class:`Coverage`."""

    def __init__(self, model: Model, coverage: Coverage, rng: np.random.Generator):
        self.model = model
        self.cov = coverage
        self.rng = rng
        self.tables = Tables(model)
        self.compiler = Compiler(self.tables)
        self.doms = [v.domain for v in model.action_vars]
        self._prepared: dict[int | None, tuple] = {}
        self._frames: dict[tuple[int, int], bool] = {}
        self._rules: dict = {}
        self._plans: dict = {}
        self.work = 0  # rule conditions evaluated (rows x rules): the exact search's budget
        self.terminal_fn = self.compiler.bool_fn(model.terminal)
        self.terminal_layer = reward_key_layer(model)

    # --- per action: the rules that can still hold, compiled ---------------------------

    def prepared(self, a: int | None):
        hit = self._prepared.get(a)
        if hit is None:
            hit = self._prepared[a] = self._prepare(a)
        return hit

    def _prepare(self, a: int | None):
        m = self.model
        spec = Specializer(None if a is None else m.actions[a].assignment, self.doms)
        fold = spec.fold
        pre = None if a is None else self.compiler.bool_fn(fold(m.actions[a].precondition))
        layers = []
        if a is not None:
            values = [dom[i] for dom, i in zip(self.doms, m.actions[a].assignment)]
            for name, cpds, tables in (("interm", m.interm_cpds, self.tables.interm),
                                       ("next", m.next_cpds, self.tables.state)):
                per_var = []
                for k, cpd in enumerate(cpds):
                    rules = []
                    for ri, rule in enumerate(cpd.rules):
                        compiled = self._rule(name, k, ri, rule, tables[k])
                        if admits(compiled[0], values):
                            rules.append((ri, compiled[1], compiled[2], compiled[3]))
                    per_var.append(rules)
                layers.append((name, per_var, tables))
        reward = m.reward if a is not None else m.terminal_reward
        rlayer = "reward" if a is not None else self.terminal_layer
        terms = []
        for ti, t in enumerate(reward.terms):
            if a is not None:
                if admits(action_tests(t.condition), values):
                    terms.append((ti, self.compiler.bool_fn(t.condition)))
                continue
            c = fold(t.condition)
            if c != FALSE:
                terms.append((ti, self.compiler.bool_fn(c)))
        return pre, layers, (rlayer, reward.mode, terms)

    def _rule(self, name, k, ri, rule, table):
        """(action tests, condition function, outcomes) of one rule, compiled once for every action.

        A rule's top-level tests of the action decide, without folding, whether
        it can hold under an action; the rest of the condition is evaluated with
        the action's values in the batch.
        """
        key = (name, k, ri)
        hit = self._rules.get(key)
        if hit is None:
            outs = [self._outcome(o.prob, o.value, table) for o in rule.dist.outcomes]
            hit = self._rules[key] = (action_tests(rule.condition), self.compiler.bool_fn(rule.condition), outs,
                                      lookup_tests(rule.condition, self.tables))
        return hit

    def _outcome(self, prob, value, table):
        from ..ir.expr import Const

        if isinstance(prob, Const) and isinstance(value, Const):
            return (float(prob.value) if is_numeric(prob.value) else 0.0, table.index_of_value(value.value), None, None)
        return (None, None, self.compiler.num_fn(prob), self.compiler.compile(value))

    def applicable(self, states: np.ndarray) -> np.ndarray:
        """(n, A) applicability of every action."""
        n = states.shape[0]
        batch = Batch(states)
        out = np.zeros((n, len(self.model.actions)), dtype=bool)
        for a in range(len(self.model.actions)):
            pre = self.prepared(a)[0]
            out[:, a] = full(pre(batch), n, bool)
        return out

    def terminal(self, states: np.ndarray) -> np.ndarray:
        return full(self.terminal_fn(Batch(states)), states.shape[0], bool)

    # --- the distributions ------------------------------------------------------------------

    def triplets(self, outs, batch: Batch, table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, value index, prob) of one rule's distribution on every row of ``batch``."""
        n = batch.n
        rows_l, idx_l, p_l = [], [], []
        for p, k, pf, vfk in outs:
            if pf is None:
                if p == 0 or k < 0:
                    continue
                rows_l.append(np.arange(n))
                idx_l.append(np.full(n, k, np.int64))
                p_l.append(np.full(n, p))
                continue
            pr = full(pf(batch), n, float)
            ks = value_indices(vfk[0](batch), vfk[1], table, n)
            keep = (pr != 0) & (ks >= 0)
            rows_l.append(np.flatnonzero(keep))
            idx_l.append(ks[keep])
            p_l.append(pr[keep])
        if not rows_l:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        return np.concatenate(rows_l), np.concatenate(idx_l), np.concatenate(p_l)

    def _differ(self, a_outs, b_outs, batch: Batch, table) -> np.ndarray:
        """Rows of ``batch`` where two rules' distributions differ."""
        width = table.size + 1
        ra, ka, pa = self.triplets(a_outs, batch, table)
        rb, kb, pb = self.triplets(b_outs, batch, table)
        keys = np.concatenate([ra * width + ka, rb * width + kb])
        vals = np.concatenate([pa, -pb])
        if keys.size == 0:
            return np.zeros(batch.n, dtype=bool)
        uniq, inv = np.unique(keys, return_inverse=True)
        net = np.bincount(inv.ravel(), weights=vals)
        bad = uniq[np.abs(net) > PROB_TOLERANCE] // width
        out = np.zeros(batch.n, dtype=bool)
        out[bad] = True
        return out

    # --- one step ---------------------------------------------------------------------------------

    def expand(self, states: np.ndarray, a: int, sample: bool = False):
        """Evaluate action ``a`` on ``states`` (where it applies); successors as (rows, source, prob).

        With ``sample`` each row keeps one outcome per variable (drawn by its
        probability): a rollout's step. Every rule's condition is evaluated on
        every branch and recorded.
        """
        cov = self.cov
        n = states.shape[0]
        cov.pairs += n
        _pre, layers, reward = self.prepared(a)
        Vs, Vi = len(self.model.state_vars), len(self.model.interm_vars)
        action_row = np.array([self.model.actions[a].assignment], dtype=np.int64).reshape(1, -1)
        batch = Batch(states, action_row, np.zeros((n, Vi), np.int64), np.zeros((n, Vs), np.int64))
        base = np.arange(n)
        prob = np.ones(n)
        for name, per_var, tables in layers:
            cpds = self.model.interm_cpds if name == "interm" else self.model.next_cpds
            for k, rules in enumerate(per_var):
                r, idx, p = self.decide(name, k, rules, cpds[k].default, tables[k], batch, a)
                batch, base, prob = self.branch(batch, base, prob, r, idx, p, name, k, sample)
        self.reward(reward, batch, a)
        return batch.nxt, base, prob

    def decide(self, name, k, rules, default, table, batch: Batch, a: int):
        cov = self.cov
        n = batch.n
        first = np.full(n, -1, dtype=np.int64)
        by_rule = {}
        plan_key = (a, name, k)
        plan = self._plans.get(plan_key)
        if plan is None:
            plan = self._plans[plan_key] = Plan(rules, self.model, self.tables)
            for ri, *_rest in rules:
                if (name, k, ri) not in cov.evaluated:
                    cov.note(cov.evaluated, (name, k, ri), batch.cur, np.arange(min(n, 1)), a)
        matches = plan.evaluate(batch)
        self.work += n * (plan.n_rules + 1)
        if n and plan.n_rules:
            has = matches.any(axis=1)
            fpos = np.argmax(matches, axis=1)
            first = np.where(has, plan.ris[fpos], -1)
            for pos in np.flatnonzero(matches.any(axis=0)):
                key = (name, k, int(plan.ris[pos]))
                if key not in cov.matched:
                    cov.note(cov.matched, key, batch.cur, np.flatnonzero(matches[:, pos])[:1], a)
            for pos in np.unique(fpos[has]):
                ri = int(plan.ris[pos])
                by_rule[ri] = rules[pos][2]
                if (name, k, ri) not in cov.fired:
                    cov.note(cov.fired, (name, k, ri), batch.cur, np.flatnonzero(has & (fpos == pos))[:1], a)
            later = matches & (np.arange(plan.n_rules)[None, :] > fpos[:, None])
            for pos in np.flatnonzero(later.any(axis=0)):
                self._overlaps(name, k, int(plan.ris[pos]), rules[pos][2], first, later[:, pos], by_rule, table,
                               batch, a)
        rows_out, idx_out, p_out = [], [], []
        for ri in np.unique(first[first >= 0]):
            rows = np.flatnonzero(first == ri)
            sub = batch.take(rows)
            r, kk, pp = self.triplets(by_rule[ri], sub, table)
            neg = pp < 0
            if neg.any() or np.isnan(pp).any():
                self._bad_sum((name, k, int(ri)), float("nan"), rows[r[neg | np.isnan(pp)]], batch, a)
                pp = np.where(neg | np.isnan(pp), 0.0, pp)
            total = np.bincount(r, weights=pp, minlength=rows.size)
            off = np.abs(total - 1.0) > PROB_TOLERANCE
            if off.any():
                bad = np.flatnonzero(off)
                self._bad_sum((name, k, int(ri)), float(total[bad[0]]), rows[bad], batch, a)
                scale = np.where(total > 0, total, 1.0)
                pp = pp / scale[r]
            keep = pp > 0
            rows_out.append(rows[r[keep]])
            idx_out.append(kk[keep])
            p_out.append(pp[keep])
            none = np.flatnonzero(total <= 0)  # no outcome at all: it drops out, as a gap would
            if none.size:
                rows_out.append(rows[none])
                idx_out.append(np.full(none.size, table.size, np.int64))
                p_out.append(np.ones(none.size))
        rest = np.flatnonzero(first < 0)
        if rest.size:
            kind = default.kind
            if kind is DefaultKind.PERSIST and name == "next":
                ks = batch.cur[rest, k]
            elif kind is DefaultKind.VALUE:
                ks = np.full(rest.size, table.index_of_value(default.value), np.int64)
            else:  # UNDEF (HYPE drops it), ERROR (RDDL: undefined), PERSIST of a per-step variable
                cov.note(cov.gaps, (name, k), batch.cur, rest, a)
                ks = np.full(rest.size, table.size, np.int64)
            rows_out.append(rest)
            idx_out.append(ks.astype(np.int64))
            p_out.append(np.ones(rest.size))
        return np.concatenate(rows_out), np.concatenate(idx_out), np.concatenate(p_out)

    def _overlaps(self, name, k, ri, outs, first, earlier, by_rule, table, batch, a):
        cov = self.cov
        if name == "next" and self._frame(k, ri):
            return  # "otherwise it keeps its value": dead exactly where an earlier rule changes it, as meant
        cpds = self.model.interm_cpds if name == "interm" else self.model.next_cpds
        for rj in np.unique(first[earlier]):
            pair = ((name, k, int(rj)), (name, k, ri))
            if pair in cov.overlaps:
                continue
            if self.model.language == "rddl" and cpds[k].rules[int(rj)].source == cpds[k].rules[ri].source:
                continue  # the branches of one RDDL cpf: its if-then-else orders them
            rows = np.flatnonzero(earlier & (first == rj))
            differ = self._differ(by_rule[rj], outs, batch.take(rows), table)
            if differ.any():
                cov.note(cov.overlaps, pair, batch.cur, rows[differ], a)

    def _frame(self, k: int, ri: int) -> bool:
        hit = self._frames.get((k, ri))
        if hit is None:
            hit = self._frames[(k, ri)] = is_frame_rule(self.model.next_cpds[k].rules[ri], k)
        return hit

    def _bad_sum(self, key, total, rows, batch, a):
        if key not in self.cov.prob_sums and rows.size:
            self.cov.prob_sums[key] = (total, Example(tuple(int(x) for x in batch.cur[int(rows[0])]), a))

    def branch(self, batch: Batch, base, prob, r, idx, p, name, k, sample):
        n = batch.n
        counts = np.bincount(r, minlength=n)
        target_name = "interm" if name == "interm" else "nxt"
        if counts.max(initial=0) <= 1:
            getattr(batch, target_name)[r, k] = idx
            return batch, base, prob
        order = np.argsort(r, kind="stable")
        r, idx, p = r[order], idx[order], p[order]
        if sample or r.size > MAX_BRANCHES:
            if not sample:
                self.cov.sampled_branches = True
            csum = np.cumsum(p)
            starts = np.searchsorted(r, np.arange(n), side="left")
            ends = np.searchsorted(r, np.arange(n), side="right")
            before = np.where(starts > 0, csum[np.maximum(starts - 1, 0)], 0.0)
            target = before + self.rng.random(n) * (csum[ends - 1] - before)
            pick = np.clip(np.searchsorted(csum, target, side="right"), starts, ends - 1)
            getattr(batch, target_name)[:, k] = idx[pick]
            return batch, base, prob
        batch = batch.take(r)
        getattr(batch, target_name)[:, k] = idx
        return batch, base[r], prob[r] * p

    def reward(self, reward, batch: Batch, a: int | None):
        layer, mode, terms = reward
        cov = self.cov
        n = batch.n
        matched = np.zeros(n, dtype=bool)
        for ti, cond in terms:
            key = (layer, 0, ti)
            if key not in cov.evaluated:
                cov.note(cov.evaluated, key, batch.cur, np.arange(min(n, 1)), a)
            c = full(cond(batch), n, bool)
            if not c.any():
                continue
            cov.note(cov.matched, key, batch.cur, np.flatnonzero(c), a)
            new = c if mode is RewardMode.ADDITIVE else c & ~matched
            if new.any():
                cov.note(cov.fired, key, batch.cur, np.flatnonzero(new), a)
            matched |= c

    def terminal_states(self, states: np.ndarray) -> None:
        """A terminal state pays the terminal reward with no action."""
        if states.shape[0]:
            if self.cov.terminal is None:
                self.cov.terminal = Example(tuple(int(x) for x in states[0]), None)
            _pre, _layers, reward = self.prepared(None)
            self.reward(reward, Batch(states), None)


__all__ = ["Coverage", "Example", "Stepper", "reward_key_layer"]
