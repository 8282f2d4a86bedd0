"""Generated frame axioms change nothing: both styles of each domain are one MDP.

mission.pl / wandering.pl rely on symbio's generated frame axioms;
mission_hype.pl / wandering_hype.pl write every frame rule by hand, as HYPE
needs. On every reachable (state, action) pair both give the same successor
distribution and reward.
"""

from __future__ import annotations

import pytest

from symbio.compiler.mdp.flatten import build_flat
from symbio.compiler.ir.values import format_value

from ddc_cases import PAPER, compile_case


def canonical(flat):
    """{(state, action): (reward, {next state: p})} with states as sorted (name, value) tuples."""
    m = flat.model
    names = [format_value(v.name) for v in m.state_vars]

    # each variable's values formatted once (index len(domain) is undefined, as in flat.state_values)
    shown = [[format_value(v) for v in var.domain] + [None] for var in m.state_vars]
    keys = [tuple(sorted(zip(names, (shown[j][k] for j, k in enumerate(row))))) for row in flat.states.tolist()]
    out = {}
    n = flat.n_states
    for a in range(flat.n_actions):
        label = m.action_label(a)
        P = flat.P(a)
        # row s's stored entries, read off the CSR arrays (P.getrow(s) built a matrix a row: 2/3 of the test's time)
        indptr, indices, data = P.indptr, P.indices.tolist(), P.data.tolist()
        for s in range(n):
            if not flat.applicable[a, s]:
                continue
            lo, hi = indptr[s], indptr[s + 1]
            out[(keys[s], label)] = (float(flat.reward[a, s]), {keys[t]: p for t, p in zip(indices[lo:hi], data[lo:hi])})
    terminal = {keys[s]: float(flat.terminal_reward[s]) for s in range(n) if flat.terminal[s]}
    return out, terminal


@pytest.mark.parametrize("observations,domain", [(p[0], p[1]) for p in PAPER], ids=[p[0] for p in PAPER])
def test_short_and_hype_styles_are_the_same_mdp(observations, domain):
    short, short_term = canonical(build_flat(compile_case(domain, observations)))
    hype, hype_term = canonical(build_flat(compile_case(domain + "_hype", observations)))
    assert short_term == hype_term
    assert short.keys() == hype.keys()
    for key, (r, dist) in short.items():
        r2, dist2 = hype[key]
        assert r == r2, key
        assert dist.keys() == dist2.keys(), key
        for t, p in dist.items():
            assert abs(p - dist2[t]) < 1e-12, (key, t)


def test_the_hype_style_writes_most_rules_as_frame_rules():
    # the paper's complaint: two thirds of the transition rules only say "this stays the same"
    model = compile_case("mission_hype", "mission_kitchen_1.pl")
    info = model.info_dict()
    short = compile_case("mission", "mission_kitchen_1.pl").info_dict()
    assert info["frame_rules_written"] >= 20 and short["frame_rules_written"] == 0
