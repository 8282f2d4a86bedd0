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
:func:`hostile_cases` are the hand-made inputs of issue 14.
"""

from __future__ import annotations

import bisect
import copy
import glob
import importlib.util
import json
import os
import random
import re
from dataclasses import dataclass, field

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
    places: dict = field(default_factory=dict)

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


# --- mutations -----------------------------------------------------------------------------------------

TOKEN = {
    "prolog": re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?"),
    "obs-txt": re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?"),
    "rddl": re.compile(r"@?[A-Za-z_][A-Za-z0-9_\-]*'?|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?"),
    "json": re.compile(r'"(?:[^"\\\n]|\\.)*"|-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?|true|false|null'),
}
NUMBER = re.compile(r"(?<![\w.@])\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")
BIG = "1" + "0" * 5000  # 10**5000: more digits than int() converts by default
HOSTILE_NUMBERS = (BIG, "-" + "9" * 5000, "1e308", "1.0e308", "-1.0e308", "1e309", "inf", "nan", "-inf",
                   "-1", "-0.1", "0", "0.0", "1.5", "2147483648", "-2147483649", "9223372036854775808",
                   "1e-400", "1" + "0" * 400 + ".5")
WRAPPERS = {
    "prolog": (("f(", ")"), ("[", "]"), ("(", ")"), ("- ", ""), ("\\+ ", ""), ("[a|", "]")),
    "obs-txt": (("f(", ")"), ("[", "]"), ("(", ")"), ("- ", "")),
    "rddl": (("(", ")"), ("~", ""), ("- ", ""), ("[", "]")),
    "json": (("[", "]"), ('{"k": ', "}")),
}
CHAINS = {"prolog": (", ", " + ", "; ", " -> ", " * "), "obs-txt": (", ", " + "),
          "rddl": (" + ", " ^ ", " | ", " * ", ", "), "json": (", ",)}
DEPTHS = (50, 500, 5000, 20000, 100000)
LENGTHS = (100, 1000, 10000, 100000)
ODD_TEXT = ("\x00", "\ufeff", "\u202e", "é", "ß", "\u00a0", "\u2028", "😀", "\x1b[31m", "\t", "\r", "\\", "'", '"',
            "%", "/*", "*/", "//", "0'", "\x7f", "\x00" * 64)
ODD_BYTES = (b"\xff", b"\xfe\xff", b"\xc3", b"\x80", b"\xed\xa0\x80", b"\xf4\x90\x80\x80", b"\x00" * 1000)
# Clauses from issue 14 and their kin, inserted between the clauses of a DDC domain.
PROLOG_SNIPPETS = (
    "region(R) :- between(1, 100000, R).",
    "reward:t ~ val(X) := X is 2147483647 + 1.",
    "reward:t ~ val(X) := X is 2 ** 32.",
    "reward:t ~ val(X) := X is 10 ** 5000.",
    "reward:t ~ val(1.0e308) := true.",
    "reward:t ~ val(X) := X is inf.",
    "noise:t+1 ~ finite([0.9:a, 0.05:b, 1.7:c]) := true.",
    "count:t+1 ~ val(M) := count:t ~= N, M is N + 1.",
    "count:t+1 ~ val(0) := \\+ count:t ~= _.",
    "adm(action(go(N))):t := between(1, 1000000, N).",
    "loop(X) :- loop(X).\nadm(action(spin)):t := loop(1).",
    "q(X) :- q(f(X)).\nadm(action(spin)):t := q(a).",
    ":- include('mission_world.pl').",
    ":- include('/dev/zero').",
    ":- include(missing_file).",
    "located(X):t+1 ~ val(X) := located(X):t ~= X.",
    "person(P) :- person(P).",
    "object(o(N)) :- object(N).",
    "region(R) :- region(R).",
)
# Rewrites of settings the shipped files have (a pattern and what may replace it).
REWRITES = {
    "prolog": (
        (r"UsedD = \d+", ("UsedD = 2.5", "UsedD = -1", "UsedD = 0", "UsedD = 1000000000", "UsedD = " + BIG)),
        (r"(% Discount\s*\n\s*)0\.9", (r"\g<1>1.5", r"\g<1>0", r"\g<1>-0.1", r"\g<1>nan", r"\g<1>" + BIG)),
        (r"N = 300", ("N = 0", "N = -5", "N = 1000000000000")),
        (r"finite\(\[\d\.\d+:", ("finite([1.7:", "finite([-0.5:", "finite([nan:", "finite([inf:", "finite([0:")),
        (r"val\(-?\d+\)", ("val(1.0e308)", "val(-1.0e308)", "val(inf)", "val(nan)", f"val({BIG})")),
        (r"maxV\(([^()]*)\b100\)", (r"maxV(\g<1>-1)", r"maxV(\g<1>inf)", r"maxV(\g<1>1.0e308)")),
    ),
    "rddl": (
        (r"discount\s*=\s*[\d.]+;", ("discount = 1.9;", "discount = 0;", "discount = -0.1;", "discount = 1e308;")),
        (r"horizon\s*=\s*\d+;", ("horizon = 0;", "horizon = -1;", "horizon = 1000000000;", f"horizon = {BIG};")),
        (r"max-nondef-actions\s*=\s*\d+;", ("max-nondef-actions = 0;", "max-nondef-actions = -1;",
                                            "max-nondef-actions = 1000000;")),
        (r"Bernoulli\([^()]*\)", ("Bernoulli(1.5)", "Bernoulli(-0.1)", "Bernoulli(1e309)", f"Bernoulli({BIG})")),
        (r"\breward\s*=[^;]*;", ("",)),
        (r"default\s*=\s*[^,}\s]+", ("default = 1e308", f"default = {BIG}", "default = -1")),
    ),
    "json": (
        (r'"discount":\s*[-\d.eE]+', ('"discount": 1.5', '"discount": -1', '"discount": NaN', '"discount": 1e999')),
        (r'"horizon":\s*\d+', ('"horizon": -1', '"horizon": 1000000000', f'"horizon": {BIG}', '"horizon": 2.5')),
        (r'"prob":\s*[-\d.eE]+', ('"prob": 1.7', '"prob": -1', '"prob": NaN', '"prob": Infinity')),
        (r'"(arith|cmp)", "[^"]*"', (r'"\g<1>", "**"', r'"\g<1>", "//"', r'"\g<1>", ""')),
        (r'\["ref", "(cur|action|interm)", \d+\]', (r'["ref", "\g<1>", 100000]', r'["ref", "\g<1>", -1]',
                                                   r'["ref", "nxt", 0]', r'["ref", "\g<1>"]')),
    ),
}


COMMENT = {"prolog": re.compile(r"%[^\n]*|/\*.*?\*/", re.S), "obs-txt": re.compile(r"#[^\n]*"),
           "rddl": re.compile(r"//[^\n]*")}


def _comments(text: str, lang: str) -> list[tuple[int, int]]:
    pattern = COMMENT.get(lang)
    return [m.span() for m in pattern.finditer(text)] if pattern else []


def _in_comment(i: int, spans: list[tuple[int, int]]) -> bool:
    k = bisect.bisect_right(spans, (i, float("inf"))) - 1
    return k >= 0 and spans[k][0] <= i < spans[k][1]


def _pos(rng: random.Random, text: str, lang: str = "") -> int:
    """A random position, outside comments (a mutation there would change nothing)."""
    spans = _comments(text, lang)
    for _ in range(20):
        i = rng.randrange(len(text) + 1)
        if not _in_comment(i, spans):
            return i
    return i


def _span(rng: random.Random) -> int:
    return rng.choice((1, 1, 1, 2, 3, 5, 10, 50, 500))


def op_delete(rng, text, lang):
    i, n = _pos(rng, text, lang), _span(rng)
    return text[:i] + text[i + n:], f"delete({i},{n})"


def op_duplicate(rng, text, lang):
    i, n = _pos(rng, text, lang), _span(rng)
    return text[:i + n] + text[i:i + n] + text[i + n:], f"duplicate({i},{n})"


def op_swap(rng, text, lang):
    i, n = _pos(rng, text, lang), _span(rng)
    return text[:i] + text[i + n:i + 2 * n] + text[i:i + n] + text[i + 2 * n:], f"swap({i},{n})"


def _tokens(text, lang, pattern=None):
    """The tokens of ``text`` outside its comments."""
    spans = _comments(text, lang)
    return [m for m in (pattern or TOKEN[lang]).finditer(text) if not _in_comment(m.start(), spans)]


def op_token(rng, text, lang):
    toks = _tokens(text, lang)
    if not toks:
        return op_delete(rng, text, lang)
    m, other = rng.choice(toks), rng.choice(toks).group()
    return text[:m.start()] + other + text[m.end():], f"token({m.start()}:{m.group()[:20]!r}->{other[:20]!r})"


def op_number(rng, text, lang):
    toks = _tokens(text, lang, NUMBER) or _tokens(text, lang)
    if not toks:
        return op_delete(rng, text, lang)
    m, new = rng.choice(toks), rng.choice(HOSTILE_NUMBERS)
    if lang == "json" and m.group().startswith('"') and rng.random() < 0.5:
        new = f'"{new}"'
    return text[:m.start()] + new + text[m.end():], f"number({m.start()}:{m.group()[:20]!r}->{new[:12]}..{len(new)})"


def op_nest(rng, text, lang):
    toks = _tokens(text, lang) or [re.match("", text)]
    m, (left, right), depth = rng.choice(toks), rng.choice(WRAPPERS[lang]), rng.choice(DEPTHS)
    new = left * depth + m.group() + right * depth
    return text[:m.start()] + new + text[m.end():], f"nest({m.start()},{left.strip()!r},{depth})"


def op_chain(rng, text, lang):
    toks = _tokens(text, lang) or [re.match("", text)]
    m, sep, length = rng.choice(toks), rng.choice(CHAINS[lang]), rng.choice(LENGTHS)
    new = sep.join([m.group()] * length)
    if lang == "json":
        new = "[" + new + "]"
    return text[:m.start()] + new + text[m.end():], f"chain({m.start()},{sep.strip()!r},{length})"


def op_truncate(rng, text, lang):
    i = _pos(rng, text, lang)
    return text[:i], f"truncate({i})"


def op_odd_text(rng, text, lang):
    picks = [rng.choice(ODD_TEXT) for _ in range(rng.randint(1, 5))]
    for s in picks:
        i = _pos(rng, text, lang)
        text = text[:i] + s + text[i:]
    return text, "odd_text(" + ",".join(repr(s[:4]) for s in picks) + ")"


def op_odd_bytes(rng, text, lang):
    data = text.encode("utf-8")
    picks = [rng.choice(ODD_BYTES) for _ in range(rng.randint(1, 3))]
    for b in picks:
        i = rng.randrange(len(data) + 1)
        data = data[:i] + b + data[i:]
    return data, "odd_bytes(" + ",".join(repr(b[:4]) for b in picks) + ")"


def op_lines(rng, text, lang):
    lines = text.splitlines(keepends=True) or [""]
    code = [k for k, line in enumerate(lines) if line.strip() and not line.lstrip().startswith(("%", "//", "#"))]
    i, what = rng.choice(code or [0]), rng.choice(("dup", "dup", "delete", "swap", "shuffle"))
    if what == "dup":
        times = rng.choice((2, 10, 100, 1000))
        lines[i:i + 1] = [lines[i] if lines[i].endswith("\n") else lines[i] + "\n"] * times
        return "".join(lines), f"lines(dup {i} x{times})"
    if what == "delete":
        del lines[i]
        return "".join(lines), f"lines(delete {i})"
    if what == "swap":
        j = rng.choice(code or [0])
        lines[i], lines[j] = lines[j], lines[i]
        return "".join(lines), f"lines(swap {i},{j})"
    rng.shuffle(lines)
    return "".join(lines), "lines(shuffle)"


def op_snippet(rng, text, lang):
    if lang != "prolog":
        return op_rewrite(rng, text, lang)
    lines = text.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line[:1].isalpha() or line.startswith(":-")] or [0]
    i, snippet = rng.choice(starts), rng.choice(PROLOG_SNIPPETS)
    lines.insert(i, snippet + "\n")
    return "".join(lines), f"snippet(line {i + 1}: {snippet.splitlines()[0][:40]})"


def op_rewrite(rng, text, lang):
    rules = [(p, subs) for p, subs in REWRITES.get(lang, ()) if re.search(p, text)]
    if not rules:
        return op_number(rng, text, lang)
    pattern, subs = rng.choice(rules)
    found = list(re.finditer(pattern, text))
    m, sub = rng.choice(found), rng.choice(subs)
    new = m.expand(sub)
    return text[:m.start()] + new + text[m.end():], f"rewrite({m.group()[:30]!r}->{new[:30]!r})"


def op_json_node(rng, text, lang):
    """Replace, delete or retype one node of a JSON document (the IR's KeyError/TypeError paths)."""
    if lang != "json":
        return op_token(rng, text, lang)
    try:
        doc = json.loads(text)
    except ValueError:
        return op_token(rng, text, lang)
    slots = []

    def walk(node, depth):
        if isinstance(node, dict):
            for k, v in node.items():
                slots.append((node, k))
                walk(v, depth + 1)
        elif isinstance(node, list):
            for k, v in enumerate(node):
                slots.append((node, k))
                walk(v, depth + 1)

    walk(doc, 0)
    if not slots:
        return op_token(rng, text, lang)
    parent, key = rng.choice(slots)
    what = rng.choice(("delete", "null", "[]", "{}", "str", "0", "-1", "huge", "float", "swap", "deep", "bool"))
    marker = "\x00DEEP\x00"
    if what == "delete":
        del parent[key]
    elif what == "swap":  # another node's value here (a copy: the other may contain this one)
        other_parent, other_key = rng.choice(slots)
        parent[key] = copy.deepcopy(other_parent[other_key])
    else:
        parent[key] = {"null": None, "[]": [], "{}": {}, "str": "zzz", "0": 0, "-1": -1, "huge": 10 ** 400,
                       "float": 1e308, "deep": marker, "bool": True}[what]
    out = json.dumps(doc)
    if what == "deep":
        depth = rng.choice(DEPTHS)
        out = out.replace(json.dumps(marker), "[" * depth + "]" * depth)
    return out, f"json_node({what} {type(parent).__name__}[{str(key)[:20]}])"


OPERATORS = {
    "delete": (op_delete, 2), "duplicate": (op_duplicate, 1), "swap": (op_swap, 1), "token": (op_token, 2),
    "number": (op_number, 2), "nest": (op_nest, 1.5), "chain": (op_chain, 1.5), "truncate": (op_truncate, 1),
    "odd_text": (op_odd_text, 1), "odd_bytes": (op_odd_bytes, 0.5), "lines": (op_lines, 1.5),
    "snippet": (op_snippet, 1.5), "rewrite": (op_rewrite, 1.5), "json_node": (op_json_node, 1),
}


def mutate(rng: random.Random, text: str, lang: str) -> tuple[bytes, str]:
    """One or two mutations of ``text``; the result as bytes and what was done."""
    names = list(OPERATORS)
    weights = [OPERATORS[n][1] * (3 if n == "json_node" and lang == "json" else 1) for n in names]
    done = []
    data: str | bytes = text
    for _ in range(2 if rng.random() < 0.2 else 1):
        if isinstance(data, bytes):  # odd bytes came first: stay with bytes
            break
        op = rng.choices(names, weights)[0]
        data, what = OPERATORS[op][0](rng, data, lang)
        done.append(what)
    return (data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass")), " + ".join(done)


def _read(ctx: Context, template: str) -> str:
    with open(ctx.expand(template), encoding="utf-8") as fh:
        return fh.read()


def case(ctx: Context, seed: int, index: int, pool: list[Base] | None = None) -> Case:
    """Case ``index`` of ``seed``: a weighted pick of a shipped file and a mutation of it."""
    pool = pool if pool is not None else bases(ctx)
    rng = random.Random(f"symbio-fuzz/{seed}/{index}")
    base = rng.choices(pool, [b.weight for b in pool])[0]
    content, what = mutate(rng, _read(ctx, base.target), base.lang)
    return Case(f"s{seed}-{index}", base.kind, os.path.basename(base.target), base.argv, what, content,
                companions=base.companions)


def baseline_cases(ctx: Context) -> list[Case]:
    """Every base unchanged: each must end ``ok``, or its mutants say nothing."""
    return [Case(f"b{i}", b.kind, os.path.basename(b.target), b.argv, "unchanged",
                 _read(ctx, b.target).encode("utf-8"), companions=b.companions) for i, b in enumerate(bases(ctx))]


def corpus(ctx: Context, seed: int, n: int, start: int = 0):
    """Cases ``start .. start+n-1`` of ``seed``, made one at a time (some are megabytes)."""
    pool = bases(ctx)
    for i in range(start, start + n):
        yield case(ctx, seed, i, pool)


# --- hand-made hostile inputs (issue 14) ---------------------------------------------------------------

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
    mission, hype = _read(ctx, DDC + "/mission.pl"), _read(ctx, DDC + "/mission_hype.pl")
    rddl, inst = _read(ctx, RDDL + "/mission.rddl"), _read(ctx, RDDL + "/scenarios/mission_kitchen_1.rddl")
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

    world = _read(ctx, DDC + "/mission_world.pl")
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
             (_read(ctx, DDC + "/scenarios/mission_kitchen_2.txt")
              + "".join(f"extra_{i}: none\n" for i in range(1000))).encode()),
        Case("h-obs-3000-lines", "obs-txt", "mission_kitchen_2.txt",
             ("solve", DDC + "/mission.pl", "--observations", "{input}", "--json"), "3,000 extra observation lines",
             (_read(ctx, DDC + "/scenarios/mission_kitchen_2.txt")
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
