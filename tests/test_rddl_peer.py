"""Our grounded IPPC models agree with pyRDDLGym's simulator, the official Python RDDL simulator.

For states reached by simulating our model under a random policy, and joint
actions applicable there:

* the ground state fluents, the horizon and the discount are pyRDDLGym's;
* preconditions: pyRDDLGym's ``check_action_preconditions`` accepts exactly
  the joint actions whose precondition holds in our model (on a sample of
  joint actions, applicable or not);
* next-state marginals and the expected reward: pyRDDLGym's simulator is put
  in the state (its fluent tensors) and stepped N times; our sampler draws
  100,000 successors at once; every state variable's value frequencies and the
  mean reward must agree within SIGMA standard errors of the difference.

pyRDDLGym steps one sample at a time (a few thousand per second), so the
default run checks one pair with 2,000 samples, the slow run another
with 5,000.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from symbio.compiler.mdp.sampler import FactoredSampler
from symbio.compiler import compile_file
from symbio.compiler.ir.values import Compound

from test_rddl_corpus import CASES, instance

SIGMA = 4.5
OURS = 100_000


def _split(name):
    return (name.functor, tuple(name.args)) if isinstance(name, Compound) else (name, ())


def _plain(v):
    """pyRDDLGym names enum values without their @."""
    return v[1:] if isinstance(v, str) and v.startswith("@") else v


class Peer:
    """pyRDDLGym's simulator for one instance, set to our states and actions."""

    def __init__(self, dom, inst):
        from pyRDDLGym.core.compiler.model import RDDLPlanningModel
        from pyRDDLGym.core.env import RDDLEnv

        with contextlib.redirect_stderr(io.StringIO()):  # ply's table generation talks
            self.env = RDDLEnv(dom, inst)
        self.sim = self.env.sampler
        self.rddl = self.env.model
        self.ground = RDDLPlanningModel.ground_var

    def name(self, var) -> str:
        name, args = _split(var.name)
        return self.ground(name, [_plain(a) for a in args])

    def tensors(self, model, row) -> dict:
        """pyRDDLGym's state-fluent tensors for one of our state rows."""
        rddl = self.rddl
        out = {n: np.array(v, copy=True) for n, v in self.sim.init_values.items() if n in rddl.state_fluents}
        for var, k in zip(model.state_vars, row):
            name, args = _split(var.name)
            value = var.domain[k]
            prange = rddl.variable_ranges[name]
            if prange not in ("bool", "int", "real"):
                value = rddl.type_to_objects[prange].index(_plain(value))
            index = tuple(rddl.object_to_index[_plain(a)] for a in args)
            if index:
                out[name][index] = value
            else:
                out[name] = np.array(value, dtype=out[name].dtype)
        return out

    def action(self, model, a) -> dict:
        out = {}
        for var, k in zip(model.action_vars, model.actions[a].assignment):
            v = var.domain[k]
            out[self.name(var)] = v if isinstance(v, bool) else _plain(v)
        return out

    def _set(self, tensors):
        for name, t in tensors.items():
            self.sim.subs[name] = np.array(t, copy=True)

    def applicable(self, tensors, action) -> bool:
        self._set(tensors)
        return bool(self.sim.check_action_preconditions(self.sim.prepare_actions_for_sim(action), silent=True))

    def samples(self, tensors, action, n):
        prepared = self.sim.prepare_actions_for_sim(action)
        states, rewards = [], np.empty(n)
        for i in range(n):
            self._set(tensors)
            obs, rewards[i], _ = self.sim.step(dict(prepared))
            states.append(obs)
        return states, rewards


def cross_check(case, n_peer, states, pairs, seed=0):
    """Disagreements with pyRDDLGym: preconditions in ``states`` sampled states, marginals in ``pairs`` of them."""
    dom, inst = instance(case, 1)
    model = compile_file(dom, inst).model
    sampler = FactoredSampler(model)
    peer = Peer(dom, inst)
    rng = np.random.default_rng(seed)
    problems, checks = [], 0
    # the same ground state fluents, horizon and discount
    theirs = set(peer.rddl.ground_vars_with_value(peer.rddl.state_ranges))
    ours = {peer.name(v) for v in model.state_vars}
    if ours != theirs:
        problems.append(f"state fluents: only ours {sorted(ours - theirs)[:5]}, only pyRDDLGym's {sorted(theirs - ours)[:5]}")
    if (model.horizon, model.discount) != (peer.env.horizon, pytest.approx(peer.env.discount)):
        problems.append(f"horizon, discount: ours {model.horizon, model.discount}, pyRDDLGym's"
                        f" {peer.env.horizon, peer.env.discount}")
    # states along one random-policy trajectory of our model
    visited, s = [], sampler.initial(1, rng)
    for t in range(3 * states):
        if t % 3 == 0:
            visited.append(s[0].copy())
        live = np.flatnonzero(sampler.applicable(s)[0])
        s, _ = sampler.step(s, rng.choice(live, size=1), rng)
    for n, s in enumerate(visited):
        tensors = peer.tensors(model, s)
        app = sampler.applicable(s[None])[0]
        for a in rng.choice(len(model.actions), size=min(len(model.actions), 15), replace=False):
            theirs = peer.applicable(tensors, peer.action(model, a))
            checks += 1
            if theirs != bool(app[a]):
                problems.append(f"precondition of {model.action_label(a)}: ours {bool(app[a])}, pyRDDLGym {theirs}")
        if n >= pairs:
            continue
        a = int(rng.choice(np.flatnonzero(app)))
        label = model.action_label(a)
        peer_states, peer_rewards = peer.samples(tensors, peer.action(model, a), n_peer)
        nxt, rewards = sampler.step(np.repeat(s[None], OURS, axis=0), np.full(OURS, a), rng)
        for j, var in enumerate(model.state_vars):
            observed = np.array([_plain(ps[peer.name(var)]) for ps in peer_states], dtype=object)
            values = var.domain[1:] if var.domain == (False, True) else var.domain
            for value in values:
                p_ours = float(np.mean(nxt[:, j] == var.domain.index(value)))
                p_peer = float(np.mean(observed == _plain(value)))
                sd = np.sqrt(max(p_ours * (1 - p_ours), 1e-12) * (1 / n_peer + 1 / OURS))
                checks += 1
                if abs(p_ours - p_peer) > SIGMA * sd + 1e-12:
                    problems.append(f"P({var} = {value} | {label}): ours {p_ours:.4f}, pyRDDLGym {p_peer:.4f}")
        sd = np.sqrt(peer_rewards.var() / n_peer + rewards.var() / OURS)
        checks += 1
        if abs(peer_rewards.mean() - rewards.mean()) > SIGMA * sd + 1e-9 * max(1.0, abs(rewards.mean())):
            problems.append(f"E[reward | {label}]: ours {rewards.mean():.5f}, pyRDDLGym {peer_rewards.mean():.5f}")
    return problems, checks


@pytest.mark.parametrize("case", CASES)
def test_marginals_rewards_and_preconditions_agree_with_pyrddlgym(case):
    problems, checks = cross_check(case, n_peer=2000, states=3, pairs=1)
    assert checks >= 10
    assert not problems, problems[:10]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_marginals_agree_with_pyrddlgym_at_5000_samples(case):
    problems, checks = cross_check(case, n_peer=5000, states=2, pairs=1, seed=1)
    assert not problems, problems[:10]
