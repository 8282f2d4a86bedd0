"""The check's report: findings as text or JSON, and the findings an author marked as intended.

A comment ``check: intended KIND: why`` on a rule's line, or on the line
just before it, says the finding of that kind at that rule is meant (DDC
``% check: intended overlap: ...``, RDDL ``// check: intended ...``): the
report lists it with the reason, and it does not make the check fail.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

from ...files import read_input
from .findings import Finding
from .reach import Exploration

_INTENDED = re.compile(r"check:\s*intended\s+(?P<kind>[a-z-]+)\s*(?::\s*(?P<why>.*?))?\s*(?:\*/)?\s*$")


def _lines(path: str, cache: dict) -> list[str]:
    if path not in cache:
        try:
            cache[path] = read_input(path).decode("utf-8", errors="replace").splitlines()
        except OSError:
            cache[path] = []
    return cache[path]


def mark_intended(findings: list[Finding]) -> list[Finding]:
    """``findings`` with ``intended`` set where a ``check: intended KIND`` comment explains them."""
    cache: dict = {}
    out = []
    for f in findings:
        why = None
        for loc in (f.location, f.related):  # on the rule, or on the earlier rule of an overlap
            if loc is None or not loc.line or why:
                continue
            lines = _lines(loc.file, cache)
            for n in (loc.line, loc.line - 1):
                if 1 <= n <= len(lines):
                    m = _INTENDED.search(lines[n - 1])
                    if m and m["kind"] == f.kind:
                        why = m["why"] or "marked intended"
                        break
        out.append(dataclasses.replace(f, intended=why) if why else f)
    return out


@dataclass(frozen=True)
class Report:
    findings: list[Finding]
    exploration: Exploration
    time_s: float
    compiled: object | None

    @property
    def defects(self) -> list[Finding]:
        return [f for f in self.findings if f.intended is None]

    @property
    def intended(self) -> list[Finding]:
        return [f for f in self.findings if f.intended is not None]

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for f in self.defects:
            out[f.kind] = out.get(f.kind, 0) + 1
        return out

    def coverage_line(self) -> str:
        e = self.exploration
        if e.exact:
            how = f"{e.states} reachable states, {e.pairs} (state, action) pairs (exact)"
        else:
            how = (f"{e.episodes} sampled episodes of {e.horizon} steps: {e.states} states, {e.pairs} pairs"
                   f" ({e.note})")
        return f"{how}; {self.time_s:.2f} s"

    def to_json(self) -> dict:
        e = self.exploration
        return {
            "clean": not self.defects,
            "findings": [f.to_json() for f in self.defects],
            "intended": [f.to_json() for f in self.intended],
            "counts": self.counts(),
            "exact": e.exact,
            "reachable_states": e.states if e.exact else None,
            "sampled_states": None if e.exact else e.states,
            "pairs": e.pairs,
            "episodes": e.episodes or None,
            "note": e.note or None,
            "sampled_findings_may_be_reachable": not e.exact,
            "time_s": self.time_s,
        }

    def text(self) -> str:
        lines = []
        for f in self.defects:
            lines.extend(_finding_lines(f))
        for f in self.intended:
            lines.extend(_finding_lines(f))
        n = len(self.defects)
        summary = "no findings" if n == 0 else f"{n} finding{'s' if n != 1 else ''} (" + ", ".join(
            f"{k} {v}" for k, v in sorted(self.counts().items())) + ")"
        if self.intended:
            summary += f", {len(self.intended)} marked intended"
        lines.append(f"{summary}; {self.coverage_line()}")
        if not self.exploration.exact:
            lines.append("note: sampled, not enumerated: what the episodes did not reach (a rule that never fired, an"
                         " action never admissible, a stop never reached) may still be reachable")
        return "\n".join(lines)


def _finding_lines(f: Finding) -> list[str]:
    where = f"{f.location}: " if f.location else ""
    head = f"{where}{f.kind}: {f.message}"
    if f.count > 1:
        head += f" [{f.count} ground instances]"
    out = [head]
    if f.related is not None:
        out.append(f"  earlier rule: {f.related}")
    if f.state is not None:
        out.append(f"  example: state {f.state}" + (f" with action {f.action}" if f.action else ""))
    if f.intended is not None:
        out.append(f"  intended: {f.intended}")
    return out
