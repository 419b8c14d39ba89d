"""The accuracy targets of the issue, checked case by case on a run (docs/ACCURACY.md, "Targets").

For each of our firmware rows, on every case of the suite:

* not worse than plain Li-Griffiths (`lg-tutorial`) nor the eigenvector fit (`eig10`):
  our median worst-direction error at most NOT_WORSE_TOL above theirs (10 seeds: medians
  closer than that are within their seed-to-seed scatter);
* within ML_FACTOR x the float64 maximum-likelihood fit (`ml-lm`): 1.2 on whole-sphere
  cases, 2 on hemisphere and band cases; none for yaw-only (a level turn cannot show
  the 3-D truth);
* a refusal meets a target only on hemisphere and band cases, for one of the board's
  reasons (too little coverage, or a predicted error too large), and only where no method
  can do well (the issue's "or refuses with a clear reason where no method can do well"):
  where none of lg-tutorial, eig10 and ml-lm has a median below GOOD_DEG; a peer that
  fails (half its seeds or more) is beaten by any answer.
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
# the board's (ironfit.prediction.board_refusal, and the record's field check)
REFUSAL_REASONS = {"coverage", "uncertain", "field"}
GOOD_DEG = 1.0  # a method "does well" with a median worst-direction error below this


@dataclass(frozen=True)
class Finding:
    case: str
    method: str
    target: str  # "vs lg-tutorial", "vs eig10", "vs ml-lm"
    ok: bool
    detail: str  # the ratio, or why it is met or missed without one


def _median(case: Json, method: str) -> float | None:
    return case["summary"][method]["median_deg"]


def _refused(case: Json, method: str) -> bool:
    """Failed (median None) for the board's reasons only."""
    s = case["summary"][method]
    return s["median_deg"] is None and bool(s["reasons"]) and set(s["reasons"]) <= REFUSAL_REASONS


def _someone_does_well(case: Json) -> bool:
    medians = [_median(case, m) for m in (*PEERS, ML)]
    return any(m is not None and m < GOOD_DEG for m in medians)


def _against(case: Json, method: str, other: str, limit: float) -> tuple[bool, str]:
    ours, theirs = _median(case, method), _median(case, other)
    coverage = case["factors"]["coverage"]
    if ours is None:
        reasons = ", ".join(sorted(case["summary"][method]["reasons"])) or "?"
        if _refused(case, method) and coverage in REFUSAL_ALLOWED:
            if not _someone_does_well(case):
                return True, f"refused ({reasons})"
            return False, f"refused ({reasons}) where a method does well"
        return False, f"failed ({reasons})"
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
        f" where a refusal counts if no method is below {GOOD_DEG:g} degree)",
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
