"""The accuracy tables (plain text, the same in the terminal and in RESULTS.md) and results.json.

Every summary and ranking row shows the previous run's figure (previous.json)
beside the new one; per-case cells carry a mark when they moved.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scoring import NEAR_REL, WRONG_DEG, Score, Trial, case_summaries, standings
from suite import BASELINE, FACTORS, SEEDS, cases, level_label, one_at_a_time
from targets import lines as target_lines

FORMAT = "ironfit-accuracy/1"
MOVED_REL = 0.10  # a per-case error that changed by more than 10% (and MOVED_ABS_DEG) is marked
MOVED_ABS_DEG = 0.005

Json = dict[str, Any]


# ---- text tables -------------------------------------------------------------------------


def table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """Aligned columns: the first column and the header left, the rest right."""
    cells = [[str(c) for c in header], *[[str(c) for c in row] for row in rows]]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    lines = ["", title]
    for k, row in enumerate(cells):
        just = [
            c.ljust(w) if k == 0 or i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths))
        ]
        lines.append("  " + "  ".join(just).rstrip())
        if k == 0:
            lines.append("  " + "  ".join("-" * w for w in widths))
    return lines


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """A Markdown pipe table (docs/ACCURACY.md prints the suite with it)."""
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def fmt_deg(value: float | None) -> str:
    """Degrees with about three significant figures; None is a failure."""
    if value is None:
        return "fail"
    for limit, digits in ((1.0, 3), (10.0, 2), (100.0, 1)):
        if value < limit:
            return f"{value:.{digits}f}"
    return f"{value:.0f}"


def fmt_pct(value: float | None) -> str:
    if value is None:
        return "fail"
    pct = 100.0 * value
    return f"{pct:.3g}%" if pct < 1000.0 else f"{pct:.0f}%"


def fmt_count(value: float | None) -> str:
    return "-" if value is None else f"{value:g}"


def fmt_rank(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def _number(value: object) -> float | None:
    """A number from a previous run, or None (a failure, or not a number at all)."""
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _moved(now: float | None, prev: float | None) -> str:
    """'!' when success/failure changed, '+' worse, '-' better, '' otherwise."""
    if (now is None) != (prev is None):
        return "!"
    if now is None or prev is None:
        return ""
    if abs(now - prev) <= max(MOVED_REL * prev, MOVED_ABS_DEG):
        return ""
    return "+" if now > prev else "-"


# ---- results.json ----------------------------------------------------------------------


SIGNIFICANT = 6  # digits kept in results.json: far below any change worth a mark


def _round(value: Any) -> Any:
    """Floats to SIGNIFICANT digits, everywhere in a JSON tree."""
    if isinstance(value, float):
        return float(f"{value:.{SIGNIFICANT}g}") if math.isfinite(value) else value
    if isinstance(value, dict):
        return {k: _round(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_round(v) for v in value]
    return value


def dumps(doc: Json) -> str:
    """results.json text: nested objects one per line once they are short or deep (one line
    per trial), so a change of figures shows as a readable diff."""

    def node(value: Any, depth: int) -> str:
        flat = json.dumps(value, separators=(", ", ": "))
        if not isinstance(value, (dict, list)) or len(flat) <= 100 or depth >= 4 or not value:
            return flat
        pad, inner = " " * depth, " " * (depth + 1)
        if isinstance(value, dict):
            items = [f"{inner}{json.dumps(k)}: {node(v, depth + 1)}" for k, v in value.items()]
            return "{\n" + ",\n".join(items) + "\n" + pad + "}"
        items = [inner + node(v, depth + 1) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"

    return node(_round(doc), 0) + "\n"


def _score_json(s: Score) -> Json:
    """The numbers of a fit, or the reason of a failure."""
    if s.reason is not None:
        return {"reason": s.reason}
    return {"worst_deg": s.worst_deg, "b_rel": s.b_rel}


def to_json(trials: Sequence[Trial], methods: Sequence[tuple[str, str]]) -> Json:
    """Everything the tables show, deterministic (no times, no dates), for the next comparison."""
    names = [m for m, _ in methods]
    summaries = case_summaries(trials, names)
    return {
        "format": FORMAT,
        "suite": {
            "baseline": {f: BASELINE.level(f) for f in FACTORS},
            "seeds": list(SEEDS),
            "cases": list(summaries),
        },
        "methods": [{"name": m, "summary": s} for m, s in methods],
        "cases": [
            {
                "name": case.name,
                "factors": {f: case.factors.level(f) for f in FACTORS},
                "changes": list(case.changes),
                "observable": case.observable,
                "summary": {m: summaries[case.name][m].to_json() for m in names},
                "trials": [
                    {
                        "seed": t.seed,
                        "coverage": t.coverage,
                        "scores": {m: _score_json(t.scores[m]) for m in names},
                    }
                    for t in trials
                    if t.case.name == case.name
                ],
            }
            for case in cases()
            if case.name in summaries
        ],
        "factors": {
            factor: [
                {"level": level_label(factor, c.factors.level(factor)), "case": c.name}
                for c in one_at_a_time(factor)
            ]
            for factor in FACTORS
        },
        "ranking": {m: s.to_json() for m, s in standings(trials, names).items()},
    }


def _get(doc: Json | None, *path: str) -> Any:
    """doc[path[0]][path[1]]..., or None where the document has no such entry."""
    node: Any = doc
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


# ---- the report -----------------------------------------------------------------------


class Report:
    """The tables of one run, with the previous run's figures beside them."""

    def __init__(self, now: Json, prev: Json | None) -> None:
        self.now, self.prev = now, prev
        self.methods = [m["name"] for m in now["methods"]]
        self.cases = {c["name"]: c for c in now["cases"]}
        # A hand-edited or older previous.json must not stop the report: what does not
        # look like a case is simply not compared.
        prev_list = _get(prev, "cases")
        self.prev_cases = {
            c["name"]: c
            for c in (prev_list if isinstance(prev_list, list) else [])
            if isinstance(c, dict) and isinstance(c.get("name"), str)
        }

    def lines(self) -> list[str]:
        return [
            *self.header_lines(),
            *self.case_table("median over the seeds of the worst-direction error (degrees)",
                             "median_deg", fmt_deg, with_failures=True),
            *self.case_table("worst over the seeds of the worst-direction error (degrees)",
                             "worst_deg", fmt_deg),
            *self.case_table("median over the seeds of the hard-iron error |b - b_true| / field",
                             "median_b_rel", fmt_pct),
            *self.failure_lines(),
            *target_lines(self.now),
            *self.factor_tables(),
            *self.ranking_table(),
        ]

    def header_lines(self) -> list[str]:
        seeds = self.now["suite"]["seeds"]
        trials = sum(len(c["trials"]) for c in self.now["cases"])
        return [
            f"ironfit accuracy benchmark: {len(self.cases)} cases x {len(seeds)} seeds"
            f" ({seeds[0]}..{seeds[-1]}) = {trials} trials, {len(self.methods)} methods"
            " (suite and reading guide: docs/ACCURACY.md)",
            "previous run: bench/accuracy/previous.json (figures in brackets, cells marked)"
            if self.prev
            else "previous run: none (no previous.json)",
            *(f"  {m['name']:<13} {m['summary']}" for m in self.now["methods"]),
        ]

    def _prev_summary(self, case: str, method: str) -> Json | None:
        prev = _get(self.prev_cases.get(case), "summary", method)
        return prev if isinstance(prev, dict) else None

    def case_table(self, title: str, key: str, fmt: Any, with_failures: bool = False) -> list[str]:
        rows = []
        for name, c in self.cases.items():
            coverage = float(np.median([t["coverage"] for t in c["trials"]]))
            row: list[object] = [name, f"{100 * coverage:.0f}%"]
            for m in self.methods:
                s = c["summary"][m]
                cell = fmt(s[key])
                if with_failures and s["failures"] and s[key] is not None:
                    cell += f" {s['failures']}F"
                prev = self._prev_summary(name, m)
                mark = _moved(s[key], _number(prev.get(key))) if prev is not None else ""
                row.append(cell + (mark or " "))
            rows.append(row)
        legend = ["  cov: median share of the 72 direction bins the samples hit (truth-calibrated)"]
        if with_failures:
            legend.append("  kF: k of the seeds failed (fail: half of them or more)")
        if self.prev:
            legend.append("  vs previous run: + worse, - better (by >10%), ! failure changed")
        return [*table(title, ["case", "cov", *self.methods], rows), *legend]

    def failure_lines(self) -> list[str]:
        out = ["", "failures: method: reason x trials (cases)"]
        for m in self.methods:
            by_reason: dict[str, list[str]] = {}
            for name, c in self.cases.items():
                for reason, count in c["summary"][m]["reasons"].items():
                    by_reason.setdefault(reason, []).append(f"{name} {count}")
            for reason, where in by_reason.items():
                total = sum(int(w.rsplit(" ", 1)[1]) for w in where)
                out.append(f"  {m}: {reason} x {total} ({', '.join(where)})")
        if len(out) == 2:
            out.append("  none")
        return out

    @staticmethod
    def _summary_cell(s: Json | None) -> str:
        if s is None:
            return "-"
        cell = f"{fmt_deg(_number(s.get('median_deg')))}/{fmt_deg(_number(s.get('worst_deg')))}"
        failures = _number(s.get("failures"))
        return cell + (f" {failures:g}F" if failures else "")

    def factor_tables(self) -> list[str]:
        out = [
            "",
            "one factor at a time (the others at the baseline): median/worst over the seeds of the"
            " worst-direction error (degrees); kF = k seeds failed",
        ]
        for factor, levels in self.now["factors"].items():
            rows: list[list[object]] = []
            for entry in levels:
                case = entry["case"]
                if case not in self.cases:
                    continue  # a partial run (tests) has only some cases
                cells = [self._summary_cell(self.cases[case]["summary"][m]) for m in self.methods]
                rows.append([entry["level"], case, *cells])
                if self.prev:
                    prev = [self._summary_cell(self._prev_summary(case, m)) for m in self.methods]
                    rows.append(["  prev", "", *prev])
            baseline = level_label(factor, BASELINE.level(factor))
            out += table(f"{factor} (baseline {baseline})", [factor, "case", *self.methods], rows)
        return out

    def ranking_table(self) -> list[str]:
        ranking = self.now["ranking"]
        order = sorted(self.methods, key=lambda m: (ranking[m]["mean_rank"], m))
        rows = []
        for m in order:
            s, p = ranking[m], _get(self.prev, "ranking", m)
            p = p if isinstance(p, dict) else {}

            def pair(key: str, fmt: Any, s: Json = s, p: Json = p) -> list[str]:
                old = _number(p.get(key))
                return [fmt(s[key]), f"({fmt(old) if key in p else '-'})"]

            rows.append(
                [
                    m,
                    *pair("mean_rank", fmt_rank),
                    *pair("near_best", fmt_count),
                    *pair("median_deg", fmt_deg),
                    *pair("worst_deg", fmt_deg),
                    *pair("median_b_rel", fmt_pct),
                    *pair("failures", fmt_count),
                    *pair("wrong", fmt_count),
                ]
            )
        trials = sum(len(c["trials"]) for c in self.now["cases"])
        observable = sum(len(c["trials"]) for c in self.now["cases"] if c["observable"])
        header = ["method"]
        for label in ("mean rank", "near best", "median deg", "worst deg", "median b", "fails",
                      f">{WRONG_DEG:g} deg"):
            header += [label, "(prev)"]
        return [
            *table("overall ranking (previous run in brackets)", header, rows),
            f"  rank, near best, median and worst: the {observable} trials of the observable"
            " cases (yaw-only is not: a level recording cannot show the 3-D truth)",
            "  rank: mean place per trial (1 = best; errors to 2 digits, failures last);"
            f" near best: trials within {NEAR_REL:.0%} of the best",
            f"  fails, and >{WRONG_DEG:g} deg (a calibration returned with a worse error): all"
            f" {trials} trials",
        ]
