"""The mutation operators of the fuzzing corpus: text in, mutated text (or bytes) and what was done out.

Each operator takes a seeded ``random.Random``, the text and its language
(``prolog``, ``obs-txt``, ``rddl``, ``json``: which tokens, comments, wrappers
and rewrites apply) and returns the mutant and a short description of the edit
(``nest(412,'f(',100000)``), which is how a failure's mutation is named.
:func:`mutate` applies one, or two one time in five.
"""

from __future__ import annotations

import bisect
import copy
import json
import random
import re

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
    except (ValueError, RecursionError):  # a first mutation nested it past the decoder's depth
        return op_token(rng, text, lang)
    try:
        return _mutate_node(rng, doc)
    except RecursionError:  # nested close to the limit: walking or writing it back overflows
        return op_token(rng, text, lang)


def _mutate_node(rng, doc):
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
        raise RecursionError  # nothing to change: the caller picks a token mutation instead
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
