"""Trial-based heuristic tree search (THTS): the trials over the tree of :mod:`.tree`.

A trial:

1. from the root, while the node is not solved: choose an action by UCB1
   (actions not yet tried first, at random; solved ones skipped under
   ``dpuct``), its constant scaled by the magnitude of the node's value as
   PROST scales it; then an outcome by sampling its distribution
   (``dpuct`` resamples an outcome whose subtree is solved);
2. stop at the first node the trial creates (with ``init="none"``: at a
   solved node, i.e. the horizon or a terminal state), initialised by the
   heuristic (every action's Q, worth ``init_visits`` visits) or a rollout;
3. back the value up along the path (:mod:`.backups`).

Under ``dpuct`` a node is *solved* when its horizon is reached, it is
terminal or a reward lock, or every outcome of every action leads to a
solved node (only where the outcomes are exact, not sampled); its value is
then exact and trials go elsewhere.
"""

from __future__ import annotations

import bisect
import math
import time

import numpy as np

from .backups import backup_bellman, backup_mc, refresh
from .heuristic import steps_worth
from .tree import Chance, Node, reachable
from .world import OutOfTime, Outcomes, StateInfo


class Search:
    """One search session over a world: the transposition table and the THTS loop."""

    def __init__(self, world, heuristic, params, discount: float):
        self.world = world
        self.heuristic = heuristic
        self.params = params
        self.discount = discount
        self.backup = params.backup
        self.init = params.init
        self.exact = params.backup == "dpuct"  # solved labels (where a chance node's outcomes are exact)
        self.int_keys = world.kind == "flat"  # flat successors may come as numpy integers
        self.tt: dict[tuple, Node] = {}
        self.last_root: Node | None = None
        self.rng = np.random.default_rng()
        self._u = np.zeros(0)
        self._ui = 0
        self.trial_time = 0.0

    # --- randomness -------------------------------------------------------------

    def reseed(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.world.rng = rng
        self._u = rng.random(4096)
        self._ui = 0

    def _rand(self) -> float:
        i = self._ui
        if i >= self._u.shape[0]:
            self._u = self.rng.random(4096)
            i = 0
        self._ui = i + 1
        return self._u[i]

    # --- the tree ------------------------------------------------------------------

    def new_node(self, key, h: int, info: StateInfo | None = None) -> Node:
        """A node with its estimate; raises OutOfTime (and keeps nothing) when the world cannot answer in time."""
        if info is None:
            info = self.world.info(key)
        node = Node(key, h, info)
        if h == 0:
            node.solved = True
        elif info.terminal:
            node.v, node.solved = info.terminal_reward, True
        elif info.lock is not None:
            node.v, node.solved = info.lock * steps_worth(h, self.discount), True
        else:
            chances = [Chance(out) for out in info.outcomes]
            if self.init == "heuristic":
                q = self.heuristic.q(info, h)
                k = self.params.init_visits
                for ch, x in zip(chances, q):
                    ch.q, ch.n = x, k
                node.n = k * len(q)
                best = max(range(len(q)), key=q.__getitem__)
                node.v = q[best]
                if k > 0:
                    node.best = chances[best]
            elif self.init == "rollout":
                node.v = self._rollout(info, h)
            node.set_chances(chances)
        return node

    def mixture_root(self, keys: list, probs: list[float], h: int) -> Node:
        """A root over a distribution of states: each action's outcomes mix those of every state."""
        infos = [self.world.info(k) for k in keys]
        if any(i.terminal for i in infos):
            return Node(None, h, StateInfo(None, True, 0.0, [], []))
        common = set(infos[0].actions).intersection(*[i.actions for i in infos[1:]])
        actions = [a for a in infos[0].actions if a in common]
        outcomes = []
        for a in actions:
            succ, ps, rs, exact = [], [], [], True
            for info, p in zip(infos, probs):
                out = info.outcome(info.actions.index(a))
                succ += out.succ
                ps += [p * x for x in out.probs]
                rs += [out.rewards[o] for o in range(len(out.succ))]
                exact = exact and out.exact
            outcomes.append(Outcomes(succ, ps, rs, exact))
        node = Node(None, h, StateInfo(None, False, 0.0, actions, outcomes))
        node.set_chances([Chance(out) for out in outcomes])
        return node

    def root(self, key, h: int, deadline: float | None = None) -> tuple[Node, bool]:
        """The root node for ``key`` at ``h`` steps to go, and whether it was in the tree.

        The root's state is expanded whatever the deadline (its actions are
        the answer's domain); its heuristic estimate only if it fits.

        The table keeps only the nodes reachable from the root: the tree
        below the previous decision's chosen action, when the new root is in it.
        """
        self.world.deadline = deadline
        found = self.tt.get((key, h))
        kept = found is not None
        if found is None:
            self.tt = {}
            world = self.world
            saved, world.deadline = world.deadline, None
            try:
                info = world.info(key)  # the root's actions are needed whatever the deadline
            finally:
                world.deadline = saved
            try:
                found = self.new_node(key, h, info)
            except OutOfTime:  # no time for the heuristic: the root's actions start untried
                found = Node(key, h, info)
                found.set_chances([Chance(out) for out in info.outcomes])
            self.tt[(key, h)] = found
        elif found is not self.last_root:  # (the same root again: every node is still below it)
            self.tt = reachable(found)
        self.last_root = found
        self.world.deadline = None
        return found, kept

    def clear(self) -> None:
        """Forget the tree."""
        self.tt = {}
        self.last_root = None

    # --- the loop -------------------------------------------------------------------

    def run(self, root: Node, trials: int | None, deadline: float | None, reserve: float = 2e-4) -> dict:
        """Trials from ``root`` until ``trials`` are done, the root is solved, or ``deadline`` comes.

        ``deadline`` is a ``time.perf_counter()`` time; no trial starts that
        would, by the recent trials' mean, end later than ``reserve`` before
        it, and a world call that would is not made (the trial is dropped).
        """
        world = self.world
        world.deadline = None if deadline is None else deadline - reserve
        done = aborted = 0
        hit = False
        est = self.trial_time
        limit = math.inf if trials is None else trials
        try:
            while done < limit and not root.solved:
                t = time.perf_counter()
                if deadline is not None and t + est + reserve > deadline:
                    hit = True
                    break
                try:
                    self._trial(root)
                except OutOfTime:
                    aborted += 1
                    hit = True
                    break
                dt = time.perf_counter() - t
                # a running mean of the trials' time; one the scheduler interrupted counts at most 4 means
                est = dt if est == 0.0 else 0.9 * est + 0.1 * min(dt, 4.0 * est)
                done += 1
        finally:
            world.deadline = None
        self.trial_time = est
        return {"trials": done, "aborted_trials": aborted, "deadline_hit": hit}

    def _trial(self, root: Node) -> None:
        path = []
        node = root
        tt = self.tt
        stop_at_new = self.init != "none"
        while not node.solved:
            i = self._select_action(node)
            ch = node.chances[i]
            out = ch.out
            if out is None:
                out = ch.out = node.info.outcome(i)
                ch.version = out.version
            if out.counts is not None and ch.backups >= out.total:  # sampled outcomes: top up
                self.world.more(node.info, i)
            if ch.version != out.version:
                refresh(ch, self.backup, self.discount)
            o = self._select_outcome(ch)
            child = ch.children.get(o)
            if child is None:
                hk = (int(out.succ[o]) if self.int_keys else out.succ[o], node.h - 1)
                child = tt.get(hk)
                if child is None:
                    child = self.new_node(hk[0], hk[1])
                    tt[hk] = child
                    ch.children[o] = child
                    path.append((node, ch, o))
                    node = child
                    if stop_at_new:
                        break
                    continue
                ch.children[o] = child
            path.append((node, ch, o))
            node = child
        if self.backup == "mc":
            backup_mc(path, node, self.discount)
        else:
            backup_bellman(path, node, self.discount, self.backup == "dpuct", self.exact)

    def _select_action(self, node: Node) -> int:
        chances = node.chances
        if len(chances) == 1:
            return 0
        if node.fresh:
            fresh = [i for i, c in enumerate(chances) if c.n == 0 and not c.solved]
            if fresh:
                return fresh[int(self._rand() * len(fresh))] if len(fresh) > 1 else fresh[0]
        total = node.n  # the chance nodes' visits summed
        scale = abs(node.v)
        if scale < 1e-9:
            scale = max(abs(c.q) for c in chances) or 1.0
        coef = self.params.exploration * scale
        logn = math.log(total) if total > 1 else 0.0
        best, bi = -math.inf, 0
        skip_solved = self.exact and node.unsolved < len(chances)
        sqrt = math.sqrt
        for i, c in enumerate(chances):
            if skip_solved and c.solved:
                continue
            score = c.q + coef * sqrt(logn / c.n)
            if score > best:
                best, bi = score, i
        return bi

    def _select_outcome(self, ch: Chance) -> int:
        cdf = ch.out.cdf
        m = len(cdf)
        if m == 1:
            return 0
        top = cdf[-1]
        o = bisect.bisect_right(cdf, self._rand() * top)
        if o >= m:
            o = m - 1
        solved = ch.solved_o
        if solved is not None and o in solved:
            for _ in range(8):
                o = min(bisect.bisect_right(cdf, self._rand() * top), m - 1)
                if o not in solved:
                    return o
            open_ = [k for k in range(m) if k not in solved]
            if open_:
                ps = ch.out.probs
                w = [ps[k] for k in open_]
                x = self._rand() * sum(w)
                for k, wk in zip(open_, w):
                    x -= wk
                    if x <= 0:
                        return k
                return open_[-1]
        return o

    def _rollout(self, info: StateInfo, h: int) -> float:
        """A random walk of ``rollout_depth`` steps (at most ``h``), scaled to ``h`` when shorter."""
        depth = h if self.params.rollout_depth is None else min(h, self.params.rollout_depth)
        g, disc, total = self.discount, 1.0, 0.0
        world = self.world
        steps = 0
        while steps < depth:
            if info.terminal:
                total += disc * info.terminal_reward
                return total
            if info.lock is not None:
                return total + disc * info.lock * steps_worth(h - steps, g)
            out = info.outcome(int(self._rand() * len(info.actions)))
            cdf = out.cdf
            o = min(bisect.bisect_right(cdf, self._rand() * cdf[-1]), len(cdf) - 1)
            total += disc * out.rewards[o]
            disc *= g
            steps += 1
            if steps < depth:
                info = world.info(int(out.succ[o]) if self.int_keys else out.succ[o])
        if depth < h:
            total *= steps_worth(h, g) / steps_worth(depth, g)
        return total


