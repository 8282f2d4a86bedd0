"""The hand-made hostile inputs of issue 14: each a known way to a hang, a blow-up or a wrong answer.

They join the mutants in the long mode (ids ``h-*``); a case that knows its
answer says so in ``expect`` (an error due, a minimum value, a located warning).
"""

from __future__ import annotations

import glob
import os
import re

try:
    from .mutants import DDC, RDDL, Case, Context, read_template
    from .operators import BIG
except ImportError:  # run as a script: python tests/fuzz/runner.py
    from mutants import DDC, RDDL, Case, Context, read_template
    from operators import BIG

COUNTER_PL = """\
count:t+1 ~ val(V) := observation(count) ~= V.
adm(action(up)):t := true.
adm(action(down)):t := true.
count:t+1 ~ val(M) := action(up), count:t ~= N, M is N + 1.
count:t+1 ~ val(M) := action(down), count:t ~= N, M is N - 1.
reward:t ~ val(N) := count:t ~= N.
"""
COUNTER_RDDL = """\
domain counter_mdp {
    requirements = { reward-deterministic };
    pvariables {
        cnt : { state-fluent, int, default = 1 };
        go : { action-fluent, bool, default = false };
    };
    cpfs {
        cnt' = cnt * 2;
    };
    reward = cnt;
}
"""
COUNTER_INSTANCE = """\
instance counter_inst {
    domain = counter_mdp;
    init-state { cnt = 1; };
    max-nondef-actions = 1;
    horizon = 10;
    discount = 0.9;
}
"""


def _big_world(persons: int, regions: int) -> tuple[str, str]:
    """mission_world.pl with ``persons`` people in ``regions`` regions, and observations of every one."""
    lines = ["robot(mbot).", "object(coke)."]
    lines += [f"person(p{i})." for i in range(persons)] + [f"region(r{i})." for i in range(regions)]
    obs = ["camera_tracker(mbot): r0", "camera_tracker(coke): r1", "have_goal: want(p0,coke)", "have(coke): none",
           "recv: (none, none)", "near(coke): false"]
    obs += [f"camera_tracker(p{i}): r{i % regions}" for i in range(persons)]
    obs += [f"near(p{i}): {'true' if i % regions == 0 else 'false'}" for i in range(persons)]
    return "\n".join(lines) + "\n", "\n".join(obs) + "\n"


def hostile_cases(ctx: Context) -> list[Case]:
    """The hand-made inputs of issue 14: each a known way to a hang, a blow-up or a wrong answer."""
    mission, hype = read_template(ctx, DDC + "/mission.pl"), read_template(ctx, DDC + "/mission_hype.pl")
    rddl, inst = read_template(ctx, RDDL + "/mission.rddl"), read_template(ctx, RDDL + "/scenarios/mission_kitchen_1.rddl")
    ddc_files = sorted(os.path.basename(p) for p in glob.glob(ctx.expand(DDC + "/*.pl")))
    comp = lambda name: tuple(f"{DDC}/{f}" for f in ddc_files if f != name)  # noqa: E731
    obs = DDC + "/scenarios/mission_kitchen_1.pl"
    solve_dom = ("solve", "{input}", "--observations", obs, "--json")
    solve_world = ("solve", "{dir}/mission.pl", "--observations", obs, "--json")
    solve_rddl_dom = ("solve", "{input}", RDDL + "/scenarios/mission_kitchen_1.rddl", "--json")
    solve_rddl_inst = ("solve", RDDL + "/mission.rddl", "{input}", "--json")
    rewards_at = mission.index("reward:t")

    def with_reward(clause: str) -> bytes:
        return (mission[:rewards_at] + clause + "\n" + mission[rewards_at:]).encode()

    def ddc(name, what, content, argv=solve_dom, expect=(), **kw):
        return Case("h-" + name, "ddc-domain", "mission.pl", argv, what, content, companions=comp("mission.pl"),
                    expect=expect, **kw)

    world = read_template(ctx, DDC + "/mission_world.pl")
    big_world, big_obs = _big_world(40, 30)
    no_regions = "".join(line for line in world.splitlines(keepends=True) if not line.startswith("region("))
    out = [
        Case("h-between", "ddc-include", "mission_world.pl", solve_world, "regions by between(1, 100000, R)",
             (no_regions + "region(R) :- between(1, 100000, R).\n").encode(), companions=comp("mission_world.pl")),
        Case("h-counter", "ddc-domain", "counter.pl", ("solve", "{input}", "--observations", "{dir}/counter.txt",
                                                       "--json"),
             "a +-1 counter that grows", COUNTER_PL.encode(), extras=(("counter.txt", b"count: 0\n"),)),
        ddc("int32", "reward X is 2147483647 + 1", with_reward("reward:t ~ val(X) := X is 2147483647 + 1."),
            expect=("min_value", 2147483648.0)),
        ddc("int32-python", "reward X is 2147483647 + 1, --grounder python",
            with_reward("reward:t ~ val(X) := X is 2147483647 + 1."), solve_dom + ("--grounder", "python"),
            expect=("min_value", 2147483648.0)),
        ddc("pow32", "reward X is 2 ** 32", with_reward("reward:t ~ val(X) := X is 2 ** 32."),
            expect=("min_value", 4294967296.0)),
        ddc("finite", "finite([0.9:a, 0.05:b, 1.7:c])",
            (mission + "\nnoise:t+1 ~ finite([0.9:a, 0.05:b, 1.7:c]) := true.\n").encode(), expect=("warns",)),
        ddc("reward-inf", "reward X is inf", with_reward("reward:t ~ val(X) := X is inf."), expect=("error",)),
        ddc("reward-1e308", "reward 1.0e308", with_reward("reward:t ~ val(1.0e308) := true."), expect=("error",)),
        ddc("no-action", "no adm clause", "".join(line for line in mission.splitlines(keepends=True)
                                                  if not line.startswith("adm(")).encode()),
        Case("h-include-dev-zero", "ddc-domain", "mission.pl", solve_dom, ":- include('/dev/zero').",
             (":- include('/dev/zero').\n" + mission).encode(), companions=comp("mission.pl")),
        Case("h-big-world", "ddc-include", "mission_world.pl",
             ("solve", "{dir}/mission.pl", "--observations", "{dir}/big_world.txt", "--max-states", "1000", "--json"),
             "40 persons, 30 regions, --max-states 1000", big_world.encode(), companions=comp("mission_world.pl"),
             extras=(("big_world.txt", big_obs.encode()),), expect=("error",)),
        Case("h-obs-1000-lines", "obs-txt", "mission_kitchen_2.txt",
             ("solve", DDC + "/mission.pl", "--observations", "{input}", "--json"), "1,000 extra observation lines",
             (read_template(ctx, DDC + "/scenarios/mission_kitchen_2.txt")
              + "".join(f"extra_{i}: none\n" for i in range(1000))).encode()),
        Case("h-obs-3000-lines", "obs-txt", "mission_kitchen_2.txt",
             ("solve", DDC + "/mission.pl", "--observations", "{input}", "--json"), "3,000 extra observation lines",
             (read_template(ctx, DDC + "/scenarios/mission_kitchen_2.txt")
              + "".join(f"camera_tracker(p{i}): bed\n" for i in range(3000))).encode()),
        ddc("zeros", "256 MiB of NUL bytes as the domain (/dev/zero)", b"", special="zeros:268435456"),
        Case("h-random-obs", "obs-txt", "mission_kitchen_2.txt",
             ("solve", DDC + "/mission.pl", "--observations", "{input}", "--json"),
             "256 MiB of random bytes as observations (/dev/urandom)", b"", special="random:268435456"),
        Case("h-fifo-obs", "obs-txt", "mission_kitchen_2.txt",
             ("solve", DDC + "/mission.pl", "--observations", "{input}", "--json"), "a FIFO nobody writes",
             b"", special="fifo"),
        Case("h-rddl-no-reward", "rddl-domain", "mission.rddl", solve_rddl_dom, "RDDL domain without reward",
             re.sub(r"\breward\s*=[^;]*;", "", rddl).encode()),
        Case("h-rddl-int-doubling", "rddl-domain", "counter.rddl",
             ("solve", "{input}", "{dir}/counter_inst.rddl", "--json"), "cnt' = cnt * 2 on an int fluent",
             COUNTER_RDDL.encode(), extras=(("counter_inst.rddl", COUNTER_INSTANCE.encode()),)),
        Case("h-rddl-discount", "rddl-instance", "mission_kitchen_1.rddl", solve_rddl_inst, "discount = 1.9",
             inst.replace("discount = 0.9;", "discount = 1.9;").encode(), expect=("error",)),
        Case("h-rddl-big-horizon", "rddl-instance", "mission_kitchen_1.rddl", solve_rddl_inst,
             "horizon = 10**5000", inst.replace("horizon = 10;", f"horizon = {BIG};").encode(), expect=("error",)),
        Case("h-cli-seed", "cli", "", ("solve", DDC + "/mission.pl", "--observations", obs, "--backend", "hype",
                                       "--seed", "-1", "--episodes", "10", "--json"), "--seed -1", expect=("error",)),
        Case("h-cli-horizon", "cli", "", ("solve", DDC + "/mission.pl", "--observations", obs,
                                          "--horizon", "1000000000", "--json"), "--horizon 1000000000"),
        Case("h-cli-max-states", "cli", "", ("solve", DDC + "/mission.pl", "--observations", obs,
                                             "--max-states", "-1", "--json"), "--max-states -1", expect=("error",)),
        Case("h-cli-episodes", "cli", "", ("simulate", DDC + "/mission.pl", "--observations", obs,
                                           "--episodes", "1000000000000"), "simulate --episodes 10**12"),
    ]
    for value in ("1.5", "0", "-0.1"):
        out.append(Case(f"h-hype-discount-{value}", "ddc-domain", "mission_hype.pl", solve_dom,
                        f"setparam discount {value}",
                        re.sub(r"(% Discount\s*\n\s*)0\.9", r"\g<1>" + value, hype).encode(),
                        companions=comp("mission_hype.pl"), expect=("error",)))
    out.append(Case("h-hype-usedd", "ddc-domain", "mission_hype.pl", solve_dom, "UsedD = 2.5",
                    hype.replace("UsedD = 10", "UsedD = 2.5").encode(), companions=comp("mission_hype.pl"),
                    expect=("error",)))
    if ctx.ippc:
        folder = "{ippc}/IPPC2018/AcademicAdvising"
        if os.path.exists(ctx.expand(folder + "/domain.rddl")):
            out.append(Case("h-ippc-academic-advising", "ippc-instance", "",
                            ("solve", folder + "/domain.rddl", folder + "/instance1.rddl", "--json"),
                            "AcademicAdvising 2018 instance 1 (unchanged): its state guard"))
    return out
