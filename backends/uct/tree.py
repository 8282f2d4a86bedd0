"""The search tree: decision nodes (a state, its steps to go) and chance nodes (one per action).

Decision nodes live in a transposition table keyed by (state, steps to go),
so two paths to one state at one depth share a node: the tree is a DAG.
A chance node keeps its action's value estimate and, per outcome tried, the
subtree below it; its outcomes themselves (:class:`~.world.Outcomes`) are
the world's, shared by every node of the state.
"""

from __future__ import annotations

from .world import Outcomes, StateInfo


class Chance:
    """An action in a decision node: its value estimate and the outcomes' subtrees."""

    __slots__ = ("out", "version", "n", "backups", "q", "w", "s", "children", "used", "solved_o", "solved")

    def __init__(self, out: Outcomes | None):
        self.out = out        # None until the action is first tried (the world builds outcomes lazily)
        self.version = 0 if out is None else out.version
        self.n = 0            # visits, a heuristic's virtual visits included (UCB1 reads these)
        self.backups = 0      # trials backed up through this node
        self.q = 0.0
        self.w = 0.0          # partial Bellman: the weight of the outcomes seen ...
        self.s = 0.0          # ... and their weighted value
        self.children: dict[int, Node] = {}
        self.used: dict[int, object] | None = None  # outcome -> child value (dpuct), (visits, value) (maxuct)
        self.solved_o: set[int] | None = None       # outcomes whose subtree is solved
        self.solved = False


class Node:
    """A decision node: a state with ``h`` steps to go."""

    __slots__ = ("key", "h", "info", "chances", "n", "v", "best", "fresh", "unsolved", "solved")

    def __init__(self, key, h: int, info: StateInfo):
        self.key = key
        self.h = h
        self.info = info
        self.chances: list[Chance] = []
        self.n = 0                       # visits: the sum of the chance nodes' n
        self.v = 0.0
        self.best: Chance | None = None  # the chance node whose value is v (None: v is the node's own estimate)
        self.fresh = 0                   # chance nodes without a visit
        self.unsolved = 0                # chance nodes not solved
        self.solved = False

    def set_chances(self, chances: list[Chance]) -> None:
        self.chances = chances
        self.fresh = sum(1 for c in chances if c.n == 0)
        self.unsolved = len(chances)

    def rebest(self) -> None:
        """v and best from the chance nodes that have a value."""
        best = None
        for c in self.chances:
            if c.n > 0 and (best is None or c.q > best.q):
                best = c
        if best is not None:
            self.best, self.v = best, best.q


def update_best(node: Node, ch: Chance) -> None:
    """node.v after ``ch``'s value changed: the max over the chance nodes with a value."""
    best = node.best
    if best is None or ch.q >= node.v:
        node.best, node.v = ch, ch.q
    elif ch is best:
        node.rebest()


def reachable(root: Node) -> dict[tuple, Node]:
    """The transposition table of the nodes reachable from ``root``."""
    out = {(root.key, root.h): root}
    stack = [root]
    while stack:
        node = stack.pop()
        for ch in node.chances:
            for child in ch.children.values():
                k = (child.key, child.h)
                if k not in out:
                    out[k] = child
                    stack.append(child)
    return out
