"""The accuracy targets of the issue, checked case by case on a run (docs/ACCURACY.md, "Targets").

For each of our firmware rows, on every case of the suite:

* not worse than plain Li-Griffiths (`lg-tutorial`) nor the eigenvector fit (`eig10`):
  our median worst-direction error at most NOT_WORSE_TOL above theirs (10 seeds: medians
  closer than that are within their seed-to-seed scatter);
* within ML_FACTOR x the float64 maximum-likelihood fit (`ml-lm`): 1.2 on whole-sphere
  cases, 2 on hemisphere and band cases; none for yaw-only (a level turn cannot show
  the 3-D truth);
* a refusal meets a target only on hemisphere and band cases (the issue's "or refuses
  with a clear reason"), and only for the coverage reason; a peer that fails (half its
  seeds or more) is beaten by any answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

Json = dict[str, Any]

OURS = ("ironfit-auto", "ironfit-als-auto")  # the Uno's firmware, the Mega's
PEERS = ("lg-tutorial", "eig10")
ML = "ml-lm"
NOT_WORSE_TOL = 0.05
ML_FACTOR = {"sphere": 1.2, "hemisphere": 2.0, "band": 2.0}
REFUSAL_ALLOWED = ("hemisphere", "band")


@dataclass(frozen=True)
class Finding:
    case: str
    method: str
    target: str  # "vs lg-tutorial", "vs eig10", "vs ml-lm"
    ok: bool
    detail: str  # the ratio, or why it is met or missed without one


def _median(case: Json, method: str) -> float | None:
    return case["summary"][method]["median_deg"]


def _refused_for_coverage(case: Json, method: str) -> bool:
    s = case["summary"][method]
    return s["median_deg"] is None and set(s["reasons"]) == {"coverage"}


def _against(case: Json, method: str, other: str, limit: float) -> tuple[bool, str]:
    ours, theirs = _median(case, method), _median(case, other)
    coverage = case["factors"]["coverage"]
    if ours is None:
        if _refused_for_coverage(case, method) and coverage in REFUSAL_ALLOWED:
            return True, "refused (coverage)"
        return False, f"failed ({', '.join(case['summary'][method]['reasons']) or '?'})"
    if theirs is None:
        return True, f"{other} failed"
    ratio = ours / theirs
    return ratio <= limit, f"{ratio:.2f}x"


def check_case(case: Json, method: str) -> list[Finding]:
    """The targets of one case for one of our methods."""
    found = []
    for peer in PEERS:
        ok, detail = _against(case, method, peer, 1.0 + NOT_WORSE_TOL)
        found.append(Finding(case["name"], method, f"vs {peer}", ok, detail))
    factor = ML_FACTOR.get(case["factors"]["coverage"])
    if factor is not None:
        ok, detail = _against(case, method, ML, factor)
        found.append(Finding(case["name"], method, f"vs {ML}", ok, detail))
    return found


def check_run(doc: Json) -> list[Finding]:
    """Every target of every case, for each of OURS present in the run."""
    names = {m["name"] for m in doc["methods"]}
    return [f for m in OURS if m in names for c in doc["cases"] for f in check_case(c, m)]


def lines(doc: Json) -> list[str]:
    """The targets table and the misses, as the report prints them."""
    found = check_run(doc)
    out = [
        "",
        "targets (docs/ACCURACY.md, \"Targets\"): cases met / cases checked, median"
        " worst-direction error",
        f"  not worse: at most {NOT_WORSE_TOL:.0%} above the peer's median; ml-lm: within"
        f" {ML_FACTOR['sphere']:g}x (sphere) or {ML_FACTOR['hemisphere']:g}x (hemisphere, band,"
        " where a coverage refusal also counts)",
    ]
    for method in OURS:
        mine = [f for f in found if f.method == method]
        if not mine:
            continue
        parts = []
        for target in dict.fromkeys(f.target for f in mine):
            of = [f for f in mine if f.target == target]
            parts.append(f"{target} {sum(f.ok for f in of)}/{len(of)}")
        out.append(f"  {method:<17} {'; '.join(parts)}")
        out += [f"    missed {f.target}: {f.case} {f.detail}" for f in mine if not f.ok]
    return out
