"""The calibration result both engines return, and its JSON form.

Field meanings and units are those of docs/MODELS.md ("Measurement model and
output"); "input units" are raw counts times the --scale factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as _default
from typing import Any

import numpy as np

from .status import Status

MODELS = ("sphere", "axis", "full", "planar")
"""Models a result can carry (docs/MODELS.md); `auto` picks one of them."""

MODEL_CHOICES = ("auto", *MODELS)

BRANCH_LG = "lg"
BRANCH_FROBENIUS = "frobenius"

REASON_REQUESTED = "requested"
REASON_COPLANAR = "coplanar"
REASON_BIC = "bic"


def _zeros33() -> np.ndarray:
    return np.zeros((3, 3))


def _zeros3() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True)
class FitResult:
    """One fit. On failure every number is zero (never NaN), as in the core."""

    status: str  # "ok" or an error code of ironfit.status ("too_few", ...)
    model: str  # model used (never "auto"); on failure the model that failed
    engine: str  # "numpy" (float64 reference) or "c" (the float32 core)
    n: int  # samples used, count
    a_inv: np.ndarray = _default(default_factory=_zeros33)  # 3x3, 1 / input unit
    b: np.ndarray = _default(default_factory=_zeros3)  # hard iron, input units
    field: float = 0.0  # field magnitude, input units
    residual_rms: float = 0.0  # RMS((|h|^2 - 1) / 2), fraction of the field
    coverage: float = 0.0  # fraction of direction bins hit, 0..1
    error_deg: float = 0.0  # predicted worst-direction error, degrees (ironfit.prediction)
    branch: str = BRANCH_LG  # "lg" or "frobenius" (docs/MODELS.md, elongated ellipsoids)
    reason: str = REASON_REQUESTED  # why this model: "requested", "coplanar", "bic"
    # auto: residual_rms of sphere, axis, full (0 = that model failed)
    model_residuals: dict[str, float] = _default(default_factory=dict)
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == Status.OK.wire_name

    def calibrate(self, samples: np.ndarray) -> np.ndarray:
        """h = A_inv (m - b) for every row of `samples` (n x 3, input units): unit-sphere units."""
        return (np.asarray(samples, dtype=float) - self.b) @ self.a_inv.T

    def to_json(self) -> dict[str, Any]:
        """The `ironfit fit --json` object (docs/CLI.md); JSON numbers only, never NaN."""
        return {
            "status": self.status,
            "message": self.message,
            "model": self.model,
            "engine": self.engine,
            "A_inv": [[_num(v) for v in row] for row in self.a_inv],
            "b": [_num(v) for v in self.b],
            "field": _num(self.field),
            "n": int(self.n),
            "residual_rms": _num(self.residual_rms),
            "coverage": _num(self.coverage),
            "error_deg": _num(self.error_deg),
            "branch": self.branch,
            "reason": self.reason,
            "model_residuals": {k: _num(v) for k, v in self.model_residuals.items()},
        }


def _num(value: float) -> float:
    """A finite float for JSON; a non-finite number here is a bug upstream."""
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"non-finite number {out!r} in a fit result")
    return out


def failed(status: Status, model: str, engine: str, n: int, **extra: Any) -> FitResult:
    """A failed fit: the status, its message, and zeros everywhere else."""
    return FitResult(
        status=status.wire_name, model=model, engine=engine, n=n, message=status.message, **extra
    )
