"""Grounding time of the domestic mission domain scaled up.

The rules of ``domains/ddc/mission.pl`` with a generated world: P persons,
R regions, O objects (the paper's world is 3/3/1), and observations that
place everyone and everything. For each size: the phases of the DDC front
end, with clingo grounding (the default) and with the Python grounder alone,
median of several runs, and the number of ground instances.

    python benchmarks/ground_scale.py [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DDC = os.path.join(HERE, "..", "domains", "ddc")
SIZES = [(3, 3, 1), (10, 10, 3), (30, 20, 5)]


def world(persons: int, regions: int, objects: int) -> tuple[str, str]:
    """The facts file and an observation file for one size."""
    ps = ["robert"] + [f"person{i}" for i in range(1, persons)]
    rs = [f"region{i}" for i in range(regions)]
    os_ = ["coke"] + [f"object{i}" for i in range(1, objects)]
    facts = ["robot(mbot)."] + [f"person({p})." for p in ps] + [f"object({o})." for o in os_]
    facts += [f"region({r})." for r in rs]
    obs = [f"camera_tracker(mbot): {rs[0]}"]
    for i, p in enumerate(ps):
        obs.append(f"camera_tracker({p}): {rs[i % regions]}")
    for i, o in enumerate(os_):
        obs.append(f"camera_tracker({o}): {rs[(i + 1) % regions]}")
        obs.append(f"have({o}): none")
    obs += ["recv: (none, none)", "have_goal: want(robert,coke)"]
    for i, p in enumerate(ps):
        obs.append(f"near({p}): {'true' if i % regions == 0 else 'false'}")
    for o in os_:
        obs.append(f"near({o}): false")
    return "\n".join(facts) + "\n", "\n".join(obs) + "\n"


def measure(directory: str, grounder: str, runs: int):
    from symbio.compiler import DdcOptions, compile_file

    phases: dict[str, list[float]] = {}
    totals = []
    model = None
    for _ in range(runs):
        t0 = time.perf_counter()
        compiled = compile_file(
            os.path.join(directory, "mission.pl"), None,
            DdcOptions(observations=os.path.join(directory, "obs.txt"), grounder=grounder),
        )
        totals.append(time.perf_counter() - t0)
        for name, secs in compiled.timings.items():
            phases.setdefault(name, []).append(secs)
        model = compiled.model
    return model, {k: statistics.median(v) for k, v in phases.items()}, statistics.median(totals)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    print(f"mission domain grounding, median of {args.runs} runs (seconds)")
    print(f"{'persons/regions/objects':>24} {'grounder':>8} {'ground':>8} {'compile':>8} {'instances':>10}"
          f" {'state vars':>10} {'actions':>8}")
    for persons, regions, objects in SIZES:
        tmp = tempfile.mkdtemp(prefix="symbio-ground-")
        try:
            shutil.copy(os.path.join(DDC, "mission.pl"), tmp)
            facts, obs = world(persons, regions, objects)
            with open(os.path.join(tmp, "mission_world.pl"), "w") as fh:
                fh.write(facts)
            with open(os.path.join(tmp, "obs.txt"), "w") as fh:
                fh.write(obs)
            results = {}
            for grounder in ("asp", "python"):
                model, phases, total = measure(tmp, grounder, args.runs)
                results[grounder] = phases["ground"]
                info = model.info_dict()
                print(f"{f'{persons}/{regions}/{objects}':>24} {grounder:>8} {phases['ground']:8.3f} {total:8.3f}"
                      f" {info['ground_instances']:>10} {len(model.state_vars):>10} {len(model.actions):>8}")
            print(f"{'':>24} {'ratio':>8} {results['asp'] / results['python']:8.2f}  (clingo / Python grounding)")
        finally:
            shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
