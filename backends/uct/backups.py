"""The backup functions of THTS: Monte-Carlo (UCT), MaxUCT and DP-UCT's partial Bellman backup.

``maxuct`` and ``dpuct`` keep, per chance node, the sum of its outcomes'
weighted values and the sum of their weights; a trial updates the one
outcome it passed (the child value each outcome last contributed is
remembered), so a backup costs the same whatever the branching. When a
factored world adds samples to an action (new frequencies, new mean
rewards), :func:`refresh` recomputes the sums.
"""

from __future__ import annotations

from .tree import Chance, Node, update_best


def backup_mc(path, leaf: Node, g: float) -> None:
    """Monte-Carlo backup (UCT): every chance node on the path averages the trial's return from it."""
    ret = leaf.v
    for node, ch, o in reversed(path):
        ret = ch.out.rewards[o] + g * ret
        if ch.n == 0:
            node.fresh -= 1
        ch.n += 1
        ch.backups += 1
        ch.q += (ret - ch.q) / ch.n
        node.n += 1
        update_best(node, ch)


def backup_bellman(path, leaf: Node, g: float, dp: bool, exact: bool) -> None:
    """MaxUCT (``dp`` false: outcomes weighted by visits) or DP-UCT's partial Bellman backup (by probability).

    Decision nodes take the max of their chance nodes; with ``exact`` (DP-UCT)
    a chance node whose every outcome leads to a solved node is solved, and
    a decision node whose every chance node is.
    """
    v, solved = leaf.v, leaf.solved
    for node, ch, o in reversed(path):
        r = ch.out.rewards[o]
        used = ch.used
        if used is None:
            used = ch.used = {}
        if dp:
            p = ch.out.probs[o]
            old = used.get(o)
            if old is None:
                ch.w += p
                ch.s += p * (r + g * v)
            else:
                ch.s += p * g * (v - old)
            used[o] = v
        else:
            old = used.get(o)
            if old is None:
                ch.s += r + g * v
                used[o] = (1, v)
            else:
                k, vo = old
                ch.s += (k + 1) * (r + g * v) - k * (r + g * vo)
                used[o] = (k + 1, v)
            ch.w += 1.0
        ch.q = ch.s / ch.w
        if ch.n == 0:
            node.fresh -= 1
        ch.n += 1
        ch.backups += 1
        node.n += 1
        if exact and solved:
            so = ch.solved_o
            if so is None:
                so = ch.solved_o = set()
            if o not in so:
                so.add(o)
                if len(so) == len(ch.out.succ) and ch.out.exact and not ch.solved:
                    ch.solved = True
                    node.unsolved -= 1
        update_best(node, ch)
        solved = exact and node.unsolved == 0
        if solved:
            node.solved = True
        v = node.v


def refresh(ch: Chance, backup: str, g: float) -> None:
    """Recompute a chance node's sums after its sampled outcomes grew (new frequencies and mean rewards)."""
    out = ch.out
    ch.version = out.version
    if backup == "mc" or not ch.used:
        return
    ch.w = ch.s = 0.0
    for o, u in ch.used.items():
        r = out.rewards[o]
        if backup == "dpuct":
            p = out.probs[o]
            ch.w += p
            ch.s += p * (r + g * u)
        else:
            k, vo = u
            ch.w += k
            ch.s += k * (r + g * vo)
    ch.q = ch.s / ch.w


