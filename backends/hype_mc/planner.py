"""The HYPE planner loop: episodes from the root, epsilon-greedy on IS estimates.

One call of :meth:`HypePlanner.plan` runs N episodes of depth D from the root
(receding horizon: the caller executes the returned action, observes, calls
again). At each step of an episode:

1. a terminal state ends the episode and pays its terminal reward (HYPE's
   ``stop``); so does reaching depth 0 (V_0 = 0), as in value iteration;
2. every applicable action's Q_d(s, a) is estimated from the samples that
   previous episodes stored at depth d (:mod:`.estimator`);
3. an action is chosen: an action without support first (its value is only
   the optimistic bound; among several, the one with the best bound, ties at
   random), otherwise uniformly with probability eps and the greedy one with
   probability 1 - eps; eps moves linearly from ``eps_start`` (first
   episode) to ``eps_end`` (last episode) -- HYPE's code has these two
   swapped against its own comments, symbio follows the documented intent
   (explore much at first, little at the end). With ``unseen="explore"``
   the choice values unseen successor mass at the bound (see
   :mod:`.estimator`), the stored values do not;
4. the next state is sampled from p(.|s, a).

After the episode the values are backed up from its end and stored
(:mod:`.store`): with ``storing="max"`` (HYPE's) ``V_t = max(Qbest_t, r_t +
gamma V_{t+1})`` where Qbest_t is the best *supported* estimate seen at step
t (an unsupported action's bound is not an estimate); with
``storing="return"`` the plain return ``r_t + gamma V_{t+1}``; with
``"bellman"`` the estimate Qbest_t alone; with ``"auto"`` (the default)
``max`` wherever a state can be met again and, on the lazy path at states a
continuous draw made, ``bellman`` swept again bottom-up from time to time
(:meth:`HypePlanner._sweep`; why, with the figures: :mod:`.params`). r_t is
the expected reward R(s_t, a_t).

Beyond HYPE: the store survives between calls. When the next root is a
state the previous call sampled as a successor of its root, the samples
move one level up (depth d becomes d+1, the old root level is dropped) and
their values are backed up again bottom-up from the level below
(V_i = max over supported actions of the estimate Q_{d-1}(s'_i, .), exact at
depth 1), so they estimate values for the new, one step longer, horizons.
A deadline stops the episodes early (anytime); a fixed seed reproduces a
decision exactly when no deadline cuts it short and the session starts
empty (a new process, a new backend, or ``reuse=False``).

The returned action is the one with the best final root estimate
(``exec_action="best"``) or the one that was greedy at the root at the start
of the most episodes (``"most"``, the default; see :mod:`.params`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...errors import SolverError, UsageError
from .estimator import RootEstimate, estimate, q_values, root_estimate
from . import compiled
from .kernels import RANDOM_BLOCK, Uniforms
from .params import HypeParams
from .store import EpisodeStore


@dataclass
class PlanResult:
    """One decision: per-action root estimates (keys are action indices)."""

    action: int | None
    value: float
    q: dict[int, float]
    stderr: dict[int, float]
    samples: dict[int, int]
    ess: dict[int, float]
    episodes: int
    reused_samples: int
    deadline_hit: bool
    time_s: float
    greedy_counts: dict[int, int] = field(default_factory=dict)


def value_bounds(kernel, depth: int, discount: float, max_value: float | None) -> np.ndarray:
    """Optimistic V bound per number of steps to go, 0..depth (HYPE's maxV)."""
    if max_value is not None:
        out = np.full(depth + 1, float(max_value))
        out[0] = 0.0
        return out
    r_max, t_max = kernel.reward_bounds()
    if r_max is None or t_max is None:
        raise SolverError(
            "hype: cannot bound the value from the rewards (a reward value has no finite bound over the"
            " variables' domains);"
            " give the domain a maxV or pass max_value"
        )
    out = np.zeros(depth + 1)
    for h in range(1, depth + 1):
        cont = r_max + discount * out[h - 1] if np.isfinite(r_max) else -np.inf
        out[h] = max(t_max, cont)
    return out


SWEEP_FIRST = 25   # ``auto``, lazy path: a sweep after 25, 50, 100, 200, ... episodes, and at the end
ROOT_FLOOR = 0.5   # ``auto``, lazy path: each root action keeps at least half its share of the root ring


def sweeps_after(done: int) -> bool:
    """Whether ``auto`` sweeps after ``done`` episodes (SWEEP_FIRST times a power of two)."""
    k, r = divmod(done, SWEEP_FIRST)
    return r == 0 and k > 0 and k & (k - 1) == 0


TIE = compiled.TIE  # estimates this close to the best are its equals


def greedy_pick(q: list, x: float, eps: float) -> int:
    """An episode's greedy action at the root: the best of ``q``, equals drawn uniformly.

    ``x`` is the step's exploration draw (explore where ``x < eps``); rescaled onto its own side of ``eps``
    it is uniform again and picks among the equals, so a tie costs no draw of its own and the stream stays
    where it was. Taking the first of equals made ``most`` (the count of these picks) return the
    lowest-numbered action wherever the root's estimates tie (actions alike, or a goal no sample reached):
    on IPPC Navigation 2 at 1 s, expected score 0.79; drawn, 0.95 (TriangleTireworld 2: 0.39 -> 0.99).
    Below the root the first of equals is kept: a fixed choice there is a steadier rollout policy, and
    drawn it cost the seed paper's wandering step 1 its agreement with VI (20/20 -> 15/20 seeds).
    :mod:`.compiled` picks alike.
    """
    top = max(q) - TIE
    ties = [i for i, v in enumerate(q) if v >= top]
    if len(ties) <= 1:
        return ties[0] if ties else 0  # (none: a NaN first, as the compiled loop answers)
    u = x / eps if x < eps else (x - eps) / (1.0 - eps)
    return ties[min(int(u * len(ties)), len(ties) - 1)]


COMPILE_PAYS_STEPS = 25_000
EPISODES_PER_CALL = 1024  # episodes per call of the compiled loop (its uniforms: 1024 (1 + 3 D) doubles)


def use_compiled(kernel, params: HypeParams) -> bool:
    """Whether a decision runs in :mod:`.compiled` (the flat kernel only; same results either way).

    ``numba``: always (an error without numba); ``python``: never; ``auto``:
    once :func:`.compiled.warm` has loaded the code -- a robot session and
    ``compare`` do -- or for a decision of at least ``COMPILE_PAYS_STEPS``
    episode steps. Loading numba and the cached code takes ~0.7 s; the
    interpreted loop runs ~30 us an episode step on the case studies, so a
    one-off decision of 300 episodes of depth 10 (3,000 steps, ~0.1 s) is
    cheaper interpreted.
    """
    if params.engine == "python" or kernel.kind != "flat":
        return False
    if params.engine == "numba":
        if not compiled.warm():
            raise UsageError("hype: --hype-engine numba needs numba: pip install 'symbio[fast]'")
        return True
    if compiled.is_warm():  # auto: once a session (or compare) has loaded the code ...
        return True
    # ... or when this one decision is long enough to pay for loading it
    return params.episodes * params.first_step_ratio * params.depth >= COMPILE_PAYS_STEPS and compiled.warm()


def effective_storing(kernel, params: HypeParams) -> str:
    """The backup a decision uses: ``auto`` is ``max`` on a finite kernel (flat or factored: every
    state can be met again), per step on the lazy one (see ``storing`` in :mod:`.params`)."""
    if params.storing == "auto" and kernel.kind != "lazy":
        return "max"
    return params.storing


class HypePlanner:
    """A planning session over one kernel; keeps its episode store between calls."""

    def __init__(self, kernel, params: HypeParams, max_value: float | None = None):
        self.kernel = kernel
        self.params = params
        self.max_value = max_value if params.max_value is None else params.max_value
        self.store: EpisodeStore | None = None
        self.last_root_key = None
        self.calls = 0

    # --- reuse between decisions ------------------------------------------------

    def _compatible(self, params: HypeParams) -> bool:
        p = self.params
        return (self.store is not None and params.reuse and p.depth == params.depth and p.discount == params.discount
                and p.previous_episodes == params.previous_episodes and p.decay == params.decay)

    def _shift(self, root, bounds: np.ndarray) -> int:
        """Move the samples one level up for a new root; their values backed up again."""
        store = self.store
        kernel = self.kernel
        D = store.depth
        level_d = store.level(D)
        m = level_d.size
        key = kernel.key(root)
        seen = any(kernel.key(level_d.dst[i]) == key for i in range(m))
        if not seen:
            return 0
        new = EpisodeStore(D, store.capacity, kernel, store.decay)
        new.episodes = store.episodes
        moved = 0
        for d in range(1, D):
            old, lv = store.level(d), new.level(d + 1)
            order = old.ordered()
            k = order.size
            lv.src[:k], lv.dst[:k] = old.src[order], old.dst[order]
            lv.act[:k], lv.value[:k], lv.episode[:k] = old.act[order], old.value[order], old.episode[order]
            lv.set_count(k)
            moved += k
        gamma = self.params.discount
        fast = use_compiled(kernel, self.params)
        if fast:
            tables, sums = kernel.compiled_tables(), new.weights.sums()
        for d in range(2, D + 1):
            lv = new.level(d)
            if fast:  # the decay factors here, the per-state sums in the compiled code
                new.rebuild(d, weights=False)
                if d >= 2:
                    compiled.rebuild_level(d, *tables[:4], new.src, new.act, new.dst, new.g, new.value, new.count,
                                           new.capacity, *sums)
            else:
                lv.rebuild()
            below = new.level(d - 1) if d - 1 >= 2 else None
            values = lv.value[: lv.size].copy()
            if fast:
                compiled.rebackup_values(d, D, float(gamma), bounds[d - 2], self.params.unseen == "optimistic", values,
                                         new.dst, lv.size, new.count, new.capacity, *tables[11:15], *tables[5:11],
                                         sums[4], tables[15])
                lv.set_values(values)
                compiled.rebuild_level(d, *tables[:4], new.src, new.act, new.dst, new.g, new.value, new.count,
                                       new.capacity, *sums)
                continue
            for i in range(lv.size):
                s_next = lv.dst[i] if lv.dst.ndim > 1 else int(lv.dst[i])
                info = kernel.info(s_next)
                if info.terminal:
                    values[i] = info.terminal_reward
                    continue
                q_r, q_f, sup = q_values(kernel, below, s_next, info, gamma, bounds[d - 2])
                q = q_f if self.params.unseen == "optimistic" else q_r
                if sup is None:
                    values[i] = q.max()
                elif sup.any():
                    values[i] = q[sup].max()
            lv.set_values(values)
            lv.refresh()
        self.store = new
        return moved

    # --- one decision ---------------------------------------------------------------

    def plan(self, roots: list, root_probs: np.ndarray, params: HypeParams, started: float | None = None) -> PlanResult:
        """Run the episodes of one decision from ``roots`` (usually one state)."""
        t0 = time.perf_counter() if started is None else started
        kernel = self.kernel
        D, gamma = params.depth, params.discount
        bounds = value_bounds(kernel, D, gamma, self.max_value if params.max_value is None else params.max_value)
        reused = 0
        if self._compatible(params) and len(roots) == 1:
            reused = self._shift(roots[0], bounds)
        if reused == 0 or self.store is None:
            self.store = EpisodeStore(D, params.previous_episodes, kernel, params.decay)
        self.params = params
        # HYPE's Ratio: the first decision of a session may get more (or fewer) episodes
        n_episodes = max(1, int(round(params.episodes * params.first_step_ratio))) if self.calls == 0 \
            else params.episodes
        self.calls += 1

        rng = np.random.default_rng(params.seed)
        root_infos = [kernel.info(r) for r in roots]
        greedy_counts: dict[int, int] = {}
        if use_compiled(kernel, params):
            done, hit = self._episodes_compiled(rng, roots, root_probs, params, bounds, n_episodes, greedy_counts, t0)
        else:
            done, hit = self._episodes(rng, roots, root_probs, root_infos, params, bounds, n_episodes, greedy_counts,
                                       t0)
        return self._result(roots, root_probs, root_infos, params, bounds, greedy_counts, done, reused, hit, t0)

    def _episodes(self, rng, roots, root_probs, root_infos, params: HypeParams, bounds, n_episodes: int,
                  greedy_counts: dict, t0: float) -> tuple[int, bool]:
        """The episodes of one decision, interpreted (the reference for :mod:`.compiled`)."""
        kernel = self.kernel
        store = self.store
        D, gamma = params.depth, params.discount
        sample_next, uni = kernel.sampler_for(rng)
        if uni is None:
            uni = Uniforms(rng)
        draw = uni.next
        cum = np.cumsum(root_probs)
        views = [None] * (D + 1)  # the estimator's view of each weighed level
        for d in range(2, D + 1):
            views[d] = store.weights.view(d)
        counts = store.count
        storing = effective_storing(kernel, params)
        drawn = kernel.drawn if storing == "auto" else None
        seen_draw = False   # ``auto``: its lazy-path additions start with the first continuous draw
        select_filled = params.unseen in ("optimistic", "explore")
        backup_filled = params.unseen == "optimistic"
        single_root = len(roots) == 1
        deadline = params.deadline
        hit = False
        done = 0
        for m in range(n_episodes):
            eps = params.eps_start + (params.eps_end - params.eps_start) * (m / (n_episodes - 1) if n_episodes > 1 else 1.0)
            r_idx = 0 if len(roots) == 1 else min(int(np.searchsorted(cum, draw() * cum[-1], side="right")), len(roots) - 1)
            s = roots[r_idx]
            steps = []  # (d, s, a, r, qbest)
            nexts = []
            end_value = 0.0
            d = D
            while d >= 1:
                info = root_infos[r_idx] if d == D else kernel.info(s)
                if info.terminal:
                    end_value = info.terminal_reward
                    break
                acts = info.actions
                if acts.size == 0:
                    raise SolverError("hype: no action is applicable in a reachable non-terminal state")
                if d == 1:  # one step to go: exact (q_values without its level lookups)
                    q_r = q_f = info.rewards
                    sup = None
                else:
                    q_r, q_f, sup = estimate(kernel, views[d] if counts[d] else None, s, info, gamma, bounds[d - 1])
                # small arrays: the choice is cheaper on Python lists
                ql = (q_f if select_filled else q_r).tolist()
                qbl = ql if select_filled == backup_filled else (q_f if backup_filled else q_r).tolist()
                n_a = len(ql)
                supl = None if sup is None else sup.tolist()
                if supl is not None and False in supl:
                    # untried first: the one with the best optimistic value, ties at random
                    unsup = [i for i in range(n_a) if not supl[i]]
                    top_v = max(ql[i] for i in unsup) - 1e-9
                    top = [i for i in unsup if ql[i] >= top_v]
                    j = top[min(int(draw() * len(top)), len(top) - 1)]
                    tried = [qbl[i] for i in range(n_a) if supl[i]]
                    qbest = max(tried) if tried else None
                else:
                    x = draw()
                    best = greedy_pick(ql, x, eps) if d == D else max(range(n_a), key=ql.__getitem__)
                    if d == D and single_root:
                        a_best = info.action_list[best]
                        greedy_counts[a_best] = greedy_counts.get(a_best, 0) + 1
                    j = min(int(draw() * n_a), n_a - 1) if x < eps else best
                    qbest = max(qbl)
                if d == D and seen_draw and single_root:
                    j = self._root_floor(info, j, ROOT_FLOOR)
                a = info.action_list[j]
                s_next = sample_next(s, a)
                was_drawn = drawn is not None and drawn(s, a)
                seen_draw = seen_draw or was_drawn
                steps.append((d, s, a, info.reward_list[j], qbest, was_drawn))
                nexts.append(s_next)
                s = s_next
                d -= 1
            # back up from the end of the episode and store its samples
            v = end_value
            out = []
            for i in range(len(steps) - 1, -1, -1):
                d_t, s_t, a_t, r_t, qbest, _ = steps[i]
                out.append((d_t, s_t, a_t, nexts[i], v))
                ret = r_t + gamma * v
                if qbest is None or storing == "return":
                    v = ret
                elif storing == "max" or (storing == "auto" and not (i and steps[i - 1][5])):
                    v = max(qbest, ret)
                else:  # "bellman" (or "auto" at a state a continuous draw made): the estimate itself
                    v = qbest
            store.add_episode(out)
            done += 1
            if seen_draw and sweeps_after(done):
                self._sweep(bounds, params, drawn)
                views = [None] * 2 + [store.weights.view(d) for d in range(2, D + 1)]
                if done < n_episodes:   # ``most``: the root's greedy choices on the values before it are stale
                    greedy_counts.clear()
            if deadline is not None and time.perf_counter() - t0 >= deadline:
                hit = done < n_episodes
                break
        if seen_draw and not sweeps_after(done) and not hit:   # (past a deadline: the values as they are)
            self._sweep(bounds, params, drawn)
        return done, hit

    def _root_floor(self, info, j: int, floor: float) -> int:
        """The root action to try: the one with the fewest samples in the root's ring when it has fewer
        than ``floor`` times the ring's share of an action, else ``j``."""
        lv = self.store.level(self.store.depth)
        need = floor * lv.capacity / len(info.action_list)
        counts = np.bincount(lv.act[: lv.size], minlength=self.kernel.n_actions)
        acts = info.actions
        k = int(np.argmin(counts[acts]))
        return k if counts[acts[k]] < need else j

    def _sweep(self, bounds, params: HypeParams, drawn) -> None:
        """Back up again, bottom-up, the stored values of the states a continuous draw made (``auto``).

        Each such value was the state's best estimate when its episode stored
        it, on the samples of the level below *then*: early ones rest on
        returns of the first, exploring episodes, later ones on those, so the
        values lag, low, more with every level (measured on coke_pose.pl at 8
        steps: 23 below the twin's at the root's level). A sweep recomputes
        them from the samples stored now (V_i = the best supported estimate at
        s'_i, exact one step from the end), as the reuse between decisions
        does (:meth:`_shift`).
        """
        store, kernel, gamma = self.store, self.kernel, params.discount
        backup_filled = params.unseen == "optimistic"
        for d in range(2, store.depth + 1):
            lv = store.level(d)
            m = lv.size
            if not m:
                continue
            below = store.level(d - 1) if d - 1 >= 2 else None
            values, err = lv.value[:m].copy(), lv.err[:m].copy()
            src, act, dst = lv.src, lv.act, lv.dst
            for i in range(m):
                if not drawn(src[i], act[i]):
                    continue
                info = kernel.info(dst[i])
                if info.terminal:
                    values[i], err[i] = info.terminal_reward, 0.0
                    continue
                est = root_estimate(kernel, below, dst[i], info, gamma, bounds[d - 2], backup_filled)
                sup = est.supported
                if sup.any():
                    k = int(np.flatnonzero(sup)[np.argmax(est.q[sup])])
                    values[i] = est.q[k]
                    err[i] = est.stderr[k] if np.isfinite(est.stderr[k]) else 0.0
            lv.set_values(values)
            store.err[d, :m] = err
            store.propagated = True
            lv.refresh()

    def _episodes_compiled(self, rng, roots, root_probs, params: HypeParams, bounds, n_episodes: int,
                           greedy_counts: dict, t0: float) -> tuple[int, bool]:
        """The same episodes in :mod:`.compiled` (numba), on the same arrays and uniform stream."""
        kernel, store = self.kernel, self.store
        D = params.depth
        tables = kernel.compiled_tables()
        q, G, GV, C, table = store.weights.sums()
        # at most 1 + 3 D uniforms an episode, drawn ahead in the kernel's blocks (the same stream),
        # for at most EPISODES_PER_CALL episodes at a time (a call of 10^9 episodes must not draw them all)
        per_episode = 1 + 3 * D
        U = np.zeros(0)
        upos = np.zeros(1, np.int64)
        greedy = np.zeros(kernel.n_actions, np.int64)
        order = np.full(kernel.n_actions, -1, np.int64)
        roots_a = np.asarray(roots, np.int64)
        cum = np.cumsum(np.asarray(root_probs, np.float64))
        e0 = -1 if store.e0 is None else int(store.e0)
        deadline = params.deadline
        chunk = min(n_episodes, EPISODES_PER_CALL) if deadline is None else 1
        done, hit, m = 0, False, 0
        while m < n_episodes:
            m1 = min(n_episodes, m + chunk)
            need = (m1 - m) * per_episode
            if U.size - upos[0] < need:  # the unused rest, then the stream's next blocks
                fresh = rng.random(-(-(need - (U.size - upos[0])) // RANDOM_BLOCK) * RANDOM_BLOCK)
                U = np.concatenate((U[upos[0]:], fresh))
                upos[0] = 0
            status, ran, e0, store.episodes = compiled.run_episodes(
                m, m1, n_episodes, roots_a, cum, D, float(params.discount), bounds, float(params.eps_start),
                float(params.eps_end),
                params.unseen in ("optimistic", "explore"), params.unseen == "optimistic",
                compiled.STORING_CODES[effective_storing(self.kernel, params)], len(roots) == 1, greedy, order,
                *tables, U, upos,
                store.src, store.dst, store.act, store.value, store.episode, store.g, store.count, store.capacity,
                store.log_keep, e0, q, G, GV, C, table, store.episodes)
            done += ran
            store.e0 = None if e0 < 0 else int(e0)
            if status == compiled.NO_ACTION:
                raise SolverError("hype: no action is applicable in a reachable non-terminal state")
            m += ran
            if deadline is not None and m < n_episodes:
                if time.perf_counter() - t0 >= deadline:
                    hit = True
                    break
                chunk = min(2 * chunk, 16)
            elif deadline is None:
                chunk = min(n_episodes - m, EPISODES_PER_CALL)
        for a in order[order >= 0]:
            greedy_counts[int(a)] = int(greedy[a])
        return done, hit

    def _result(self, roots, probs, infos, params, bounds, greedy_counts, done, reused, hit, t0) -> PlanResult:
        kernel = self.kernel
        D, gamma = params.depth, params.discount
        level = self.store.level(D) if D >= 2 else None
        if all(i.terminal for i in infos):
            value = float(sum(p * i.terminal_reward for p, i in zip(probs, infos)))
            return PlanResult(None, value, {}, {}, {}, {}, done, reused, hit, time.perf_counter() - t0)
        unseen_opt = params.unseen == "optimistic"  # "explore" fills only while choosing
        ests: list[RootEstimate] = [root_estimate(kernel, level, r, i, gamma, bounds[D - 1], unseen_opt)
                                    for r, i in zip(roots, infos)]
        # actions applicable in every (non-terminal) root; Q averaged over the roots
        live = [(p, e) for p, e, i in zip(probs, ests, infos) if not i.terminal]
        common = set(int(a) for a in live[0][1].actions)
        for _, e in live[1:]:
            common &= set(int(a) for a in e.actions)
        term_value = sum(p * i.terminal_reward for p, i in zip(probs, infos) if i.terminal)
        q, se, ns, ess, sup = {}, {}, {}, {}, {}
        for a in sorted(common):
            qa = var = 0.0
            n_a = 0
            e_a = 0.0
            s_a = True
            for p, e in live:
                j = int(np.searchsorted(e.actions, a))
                qa += p * e.q[j]
                var += (p * e.stderr[j]) ** 2 if np.isfinite(e.stderr[j]) else np.inf
                n_a += int(e.samples[j])
                e_a += float(e.ess[j])
                s_a = s_a and bool(e.supported[j])
            q[a] = float(qa + term_value)
            se[a] = float(np.sqrt(var)) if np.isfinite(var) else float("nan")
            ns[a] = n_a
            ess[a] = e_a
            sup[a] = s_a
        candidates = [a for a in q if sup[a]] or list(q)
        best = max(candidates, key=lambda a: (q[a], -a))
        action = best
        if params.exec_action == "most" and greedy_counts:
            action = max(greedy_counts, key=lambda a: (greedy_counts[a], q.get(a, -np.inf), -a))
        value = max(q[a] for a in candidates)
        return PlanResult(action, float(value), q, se, ns, ess, done, reused, hit, time.perf_counter() - t0,
                          dict(greedy_counts))
