"""A seeded corpus of hostile inputs: mutants of the shipped files, and hand-made cases.

A :class:`Case` is one run of ``symbio``: the bytes of one input file (a mutant
of a shipped DDC domain, observation file, RDDL domain or instance, IPPC file or
IR JSON), the name the file takes in its case directory (so that
``:- include('mission_world.pl')`` still finds its neighbour), the companions
copied next to it, and the ``symbio`` arguments that read it with its normal
partners. Arguments and paths are templates: ``{input}`` is the mutant,
``{dir}`` its case directory, ``{repo}`` the repository, ``{ippc}`` the IPPC
corpus of ``rddlrepository``.

:func:`corpus` is deterministic: case ``i`` of seed ``s`` depends on ``(s, i)``
alone, so a case is regenerated from its id (``s<seed>-<i>``) without the others.
The operators are in ``operators.py``, the hand-made inputs of issue 14 in ``hostile.py``.
"""

from __future__ import annotations

import glob
import importlib.util
import json
import os
import random
from dataclasses import dataclass

try:
    from .operators import mutate
except ImportError:  # run as a script: python tests/fuzz/runner.py
    from operators import mutate

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DDC = "{repo}/domains/ddc"
RDDL = "{repo}/domains/rddl"
# Small IPPC 2011 instances: each compiles in about a second.
IPPC_SMALL = ("CrossingTraffic", "Elevators", "Navigation", "SkillTeaching")


@dataclass(frozen=True)
class Case:
    """One run: an input file (``content``, or a ``special`` one made on disk) and its command."""

    id: str
    kind: str  # the input kind: ddc-domain, ddc-include, obs-pl, obs-txt, obs-json, rddl-*, ippc-*, ir-json, cli
    name: str  # the input's file name in the case directory ("" for a cli case with no input)
    argv: tuple[str, ...]  # symbio's arguments (templates)
    mutation: str  # what was done to the shipped file
    content: bytes = b""
    special: str = ""  # "zeros:SIZE", "random:SIZE", "fifo": made by the runner, too big to keep
    companions: tuple[str, ...] = ()  # files (templates) copied into the case directory first
    extras: tuple[tuple[str, bytes], ...] = ()  # further files of a hand-made case
    expect: tuple = ()  # ("error",), ("min_value", x), ("warns",): what exit 0 must also satisfy

    def to_json(self) -> dict:
        """The case's description for ``case.json`` (content and extras are files beside it)."""
        data = {"id": self.id, "kind": self.kind, "name": self.name, "argv": list(self.argv),
                "mutation": self.mutation, "companions": list(self.companions)}
        if self.special:
            data["special"] = self.special
        if self.extras:
            data["extras"] = [name for name, _ in self.extras]
        if self.expect:
            data["expect"] = list(self.expect)
        return data

    def save(self, path: str, **more) -> None:
        """Keep the case as a directory: ``case.json`` (with ``more``) and its input files."""
        os.makedirs(path, exist_ok=True)
        if self.name and not self.special:
            with open(os.path.join(path, self.name), "wb") as fh:
                fh.write(self.content)
        for name, data in self.extras:
            with open(os.path.join(path, name), "wb") as fh:
                fh.write(data)
        with open(os.path.join(path, "case.json"), "w", encoding="utf-8") as fh:
            json.dump({**self.to_json(), **more}, fh, indent=1)
            fh.write("\n")

    @classmethod
    def from_dir(cls, path: str) -> "Case":
        """A regression case kept as a directory: ``case.json`` and the files it names."""
        with open(os.path.join(path, "case.json"), encoding="utf-8") as fh:
            data = json.load(fh)

        def read(name):
            with open(os.path.join(path, name), "rb") as fh:
                return fh.read()

        content = read(data["name"]) if data["name"] and not data.get("special") else b""
        return cls(data["id"], data["kind"], data["name"], tuple(data["argv"]), data["mutation"], content,
                   data.get("special", ""), tuple(data["companions"]),
                   tuple((n, read(n)) for n in data.get("extras", ())), tuple(data.get("expect", ())))


@dataclass(frozen=True)
class Base:
    """A shipped file to mutate, read with its normal partners."""

    kind: str
    target: str  # template path of the file mutated
    argv: tuple[str, ...]
    lang: str  # prolog, obs-txt, json, rddl: which tokens and structures the mutations know
    companions: tuple[str, ...] = ()
    weight: float = 1.0


@dataclass(frozen=True)
class Context:
    """Where the templates point: the repository, the IPPC corpus, the generated IR files."""

    repo: str = REPO
    ippc: str | None = None
    ir_dir: str | None = None

    def expand(self, text: str, **more: str) -> str:
        subs = {"repo": self.repo, "ippc": self.ippc or "", "ir": self.ir_dir or "", **more}
        for key, value in subs.items():
            text = text.replace("{" + key + "}", value)
        return text


def ippc_root() -> str | None:
    """The IPPC competitions of the installed ``rddlrepository``, or None."""
    spec = importlib.util.find_spec("rddlrepository")
    if spec is None or spec.origin is None:
        return None
    root = os.path.join(os.path.dirname(spec.origin), "archive", "competitions")
    return root if os.path.isdir(root) else None


def default_context(ir_dir: str | None = None) -> Context:
    return Context(REPO, ippc_root(), ir_dir)


# --- the shipped inputs ------------------------------------------------------------------------------

DDC_DOMAINS = {"mission.pl": "mission", "mission_hype.pl": "mission", "mission_clumsy.pl": "mission",
               "wandering.pl": "wandering", "wandering_hype.pl": "wandering"}
OBS_LANG = {".pl": "prolog", ".txt": "obs-txt", ".json": "json"}
# IR JSON generated once per run directory by runner.prepare(): file name -> compile arguments.
IR_SOURCES = {
    "mission_ddc.json": ("compile", DDC + "/mission.pl", "--observations", DDC + "/scenarios/mission_kitchen_1.pl"),
    "wandering_ddc.json": ("compile", DDC + "/wandering.pl", "--observations", DDC + "/scenarios/wandering_2.txt"),
    "mission_rddl.json": ("compile", RDDL + "/mission.rddl", RDDL + "/scenarios/mission_kitchen_1.rddl"),
}


def _scenarios(ctx: Context, family: str, directory: str, exts: tuple[str, ...]) -> list[str]:
    found = []
    for ext in exts:
        found += glob.glob(os.path.join(ctx.expand(directory), f"{family}_*{ext}"))
    return sorted(os.path.basename(p) for p in found)


def bases(ctx: Context) -> list[Base]:
    """Every shipped file with the partners it runs with; the corpus samples these by weight."""
    out: list[Base] = []
    ddc_files = sorted(os.path.basename(p) for p in glob.glob(ctx.expand(DDC + "/*.pl")))
    others = lambda name: tuple(f"{DDC}/{f}" for f in ddc_files if f != name)  # noqa: E731
    for family in ("mission", "wandering"):
        scen = _scenarios(ctx, family, DDC + "/scenarios", (".pl", ".txt", ".json"))
        doms = [d for d, fam in DDC_DOMAINS.items() if fam == family]
        for dom in doms:
            for obs in scen:
                out.append(Base("ddc-domain", f"{DDC}/{dom}",
                                ("solve", "{input}", "--observations", f"{DDC}/scenarios/{obs}", "--json"),
                                "prolog", others(dom), 1.5 / (len(doms) * len(scen))))
            for obs in scen:  # the included facts, mutated, read through a domain that includes them
                if dom in ("mission.pl", "wandering.pl"):
                    out.append(Base("ddc-include", f"{DDC}/mission_world.pl",
                                    ("solve", "{dir}/" + dom, "--observations", f"{DDC}/scenarios/{obs}", "--json"),
                                    "prolog", others("mission_world.pl"), 1.0 / (2 * len(scen))))
        for obs in scen:
            ext = os.path.splitext(obs)[1]
            for dom in (f"{family}.pl", f"{family}_hype.pl"):
                n = sum(1 for f in _scenarios(ctx, "*", DDC + "/scenarios", (ext,)))
                out.append(Base("obs-" + ext[1:], f"{DDC}/scenarios/{obs}",
                                ("solve", f"{DDC}/{dom}", "--observations", "{input}", "--json"),
                                OBS_LANG[ext], (), 1.0 / (2 * n)))
        insts = _scenarios(ctx, family, RDDL + "/scenarios", (".rddl",))
        for inst in insts:
            out.append(Base("rddl-domain", f"{RDDL}/{family}.rddl",
                            ("solve", "{input}", f"{RDDL}/scenarios/{inst}", "--json"), "rddl", (), 1.0 / len(insts)))
            out.append(Base("rddl-instance", f"{RDDL}/scenarios/{inst}",
                            ("solve", f"{RDDL}/{family}.rddl", "{input}", "--json"), "rddl", (), 1.0 / len(insts)))
    if ctx.ippc:
        for name in IPPC_SMALL:
            folder = "{ippc}/IPPC2011/" + name + "/MDP"
            if os.path.exists(ctx.expand(folder + "/domain.rddl")):
                out.append(Base("ippc-domain", folder + "/domain.rddl",
                                ("solve", "{input}", folder + "/instance1.rddl", "--json"), "rddl", (), 0.25))
                out.append(Base("ippc-instance", folder + "/instance1.rddl",
                                ("solve", folder + "/domain.rddl", "{input}", "--json"), "rddl", (), 0.25))
    if ctx.ir_dir:
        for name in IR_SOURCES:
            if os.path.exists(os.path.join(ctx.ir_dir, name)):
                out.append(Base("ir-json", "{ir}/" + name, ("solve", "{input}", "--json"), "json", (), 2.0 / 3))
    return out


def read_template(ctx: Context, template: str) -> str:
    """The text of a shipped file, by its template path."""
    with open(ctx.expand(template), encoding="utf-8") as fh:
        return fh.read()


def case(ctx: Context, seed: int, index: int, pool: list[Base] | None = None) -> Case:
    """Case ``index`` of ``seed``: a weighted pick of a shipped file and a mutation of it."""
    pool = pool if pool is not None else bases(ctx)
    rng = random.Random(f"symbio-fuzz/{seed}/{index}")
    base = rng.choices(pool, [b.weight for b in pool])[0]
    content, what = mutate(rng, read_template(ctx, base.target), base.lang)
    return Case(f"s{seed}-{index}", base.kind, os.path.basename(base.target), base.argv, what, content,
                companions=base.companions)


def baseline_cases(ctx: Context) -> list[Case]:
    """Every base unchanged: each must end ``ok``, or its mutants say nothing."""
    return [Case(f"b{i}", b.kind, os.path.basename(b.target), b.argv, "unchanged",
                 read_template(ctx, b.target).encode("utf-8"), companions=b.companions) for i, b in enumerate(bases(ctx))]


def corpus(ctx: Context, seed: int, n: int, start: int = 0):
    """Cases ``start .. start+n-1`` of ``seed``, made one at a time (some are megabytes)."""
    pool = bases(ctx)
    for i in range(start, start + n):
        yield case(ctx, seed, i, pool)
