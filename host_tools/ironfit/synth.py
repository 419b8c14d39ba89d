"""Synthetic recordings with a known truth (frames: ironfit.frames, docs/CSV.md).

The magnetometer reads m = A h + b + noise with h the unit field direction in
the body frame, A = field * W Q^T (W the soft-iron matrix, det 1 unless
given; Q the magnetometer chip's misalignment, identity unless
misalignment_deg is set), b the hard iron, all in raw counts; the
accelerometer reads +1 g up along the body axes. Values
are rounded to int16 counts and clipped to the int16 range (clipped samples
are counted in the truth).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from dataclasses import field as _default
from pathlib import Path
from typing import Any

import numpy as np

from . import frames
from .csvio import MAG_MGAUSS_PER_COUNT, write_recording

COVERAGES = ("sphere", "hemisphere", "band", "yaw")
MAX_TILT_DEG = {"hemisphere": 90.0, "band": 30.0, "yaw": 0.0}
INT16_MIN, INT16_MAX = -32768, 32767
TRUTH_FORMAT = "ironfit-synth-truth/1"


def _axis_ok(axis: tuple[float, ...] | None) -> bool:
    return axis is None or (len(axis) == 3 and float(np.linalg.norm(axis)) > 0.0)


@dataclass(frozen=True)
class SynthOptions:
    """Everything that defines a synthetic recording; the truth file repeats it."""

    n: int = 2000  # samples
    seed: int = 1
    field: float = 6000.0  # field magnitude, counts (6000 counts = 480 mgauss at +-2 gauss)
    inclination_deg: float = 60.0  # field dip below the horizon
    max_ratio: float = 1.5  # random soft iron: longest / shortest axis at most this
    axes: tuple[float, float, float] | None = None  # soft-iron axis lengths (relative)
    rotation: str = "random"  # soft-iron axes: "random" or "none" (along the body axes)
    soft_iron: tuple[float, ...] | None = None  # 9 numbers, row-major; overrides axes
    hard_iron: tuple[float, float, float] | None = None  # counts; default random
    max_hard_iron: float = 2000.0  # random hard iron: each axis uniform in +-this, counts
    noise: float = 0.005  # magnetometer noise per axis, standard deviation / field
    accel_noise: float = 0.002  # accelerometer noise per axis, standard deviation / 1 g
    counts_per_g: float = 16384.0  # accelerometer sensitivity, counts per g
    coverage: str = "sphere"  # orientations: sphere, hemisphere, band (tilt <= 30), yaw
    outliers: float = 0.0  # fraction of samples with a spike of 1..3 x field added
    # The magnetometer chip rotated by this angle (degrees) against the body /
    # accelerometer axes, about misalignment_axis (body frame; None = a random
    # axis from its own generator, so every other draw stays what it was).
    misalignment_deg: float = 0.0
    misalignment_axis: tuple[float, float, float] | None = None

    def check(self) -> None:
        """ValueError naming the first option out of range."""
        rules = [
            (self.n >= 1, "n must be at least 1"),
            (self.field > 0, "field must be positive"),
            (self.max_ratio >= 1, "max_ratio must be at least 1"),
            (self.rotation in ("random", "none"), "rotation must be random or none"),
            (self.max_hard_iron >= 0, "max_hard_iron must not be negative"),
            (self.noise >= 0 and self.accel_noise >= 0, "noise must not be negative"),
            (self.counts_per_g > 0, "counts_per_g must be positive"),
            (self.coverage in COVERAGES, f"coverage must be one of {', '.join(COVERAGES)}"),
            (0 <= self.outliers <= 1, "outliers must be a fraction 0..1"),
            (self.axes is None or min(self.axes) > 0, "axes must be positive"),
            (self.soft_iron is None or len(self.soft_iron) == 9, "soft_iron needs 9 numbers"),
            (_axis_ok(self.misalignment_axis), "misalignment_axis needs 3 numbers, not all zero"),
        ]
        for ok, message in rules:
            if not ok:
                raise ValueError(message)
        if self.soft_iron is not None and abs(np.linalg.det(self.soft_iron_matrix())) < 1e-9:
            raise ValueError("soft_iron must be invertible")

    def soft_iron_matrix(self) -> np.ndarray:
        assert self.soft_iron is not None
        return np.array(self.soft_iron, dtype=float).reshape(3, 3)


@dataclass(frozen=True)
class Truth:
    """What the recording was made from: m = A h + b with |h| = 1 (counts)."""

    a: np.ndarray  # 3x3, counts
    b: np.ndarray  # counts
    field: float  # counts
    soft_iron: np.ndarray  # W, A = field * W Q^T
    clipped_samples: int  # samples with any value clipped to the int16 range
    outlier_samples: int
    options: SynthOptions
    # Q: the magnetometer's axes in the body frame (columns); a magnetometer
    # reads Q^T v of a body-frame vector v. Identity without misalignment.
    misalignment: np.ndarray = _default(default_factory=lambda: np.eye(3))

    @property
    def radius(self) -> float:
        """det(A)^(1/3): the field a fit reports (equal to `field` when det W = 1)."""
        return float(np.cbrt(np.linalg.det(self.a)))

    @property
    def a_inv_symmetric(self) -> np.ndarray:
        """The symmetric calibration sqrtm((A A^T)^-1) that every ironfit fit estimates.

        With a misalignment Q (and a symmetric W) it maps m - b to Q^T h, not
        h: it inverts field * W, and the rotation Q^T is invisible to the
        magnetometer (docs/MODELS.md, "Accelerometer alignment (host)").
        """
        e, vecs = np.linalg.eigh(np.linalg.inv(self.a @ self.a.T))
        return (vecs * np.sqrt(e)) @ vecs.T

    def to_json(self) -> dict[str, Any]:
        return {
            "format": TRUTH_FORMAT,
            "model": "m = A h + b, |h| = 1, m in magnetometer counts",
            "A": self.a.tolist(),
            "b": self.b.tolist(),
            "field": self.field,
            "radius": self.radius,
            "A_inv_symmetric": self.a_inv_symmetric.tolist(),
            "soft_iron": self.soft_iron.tolist(),
            "misalignment": self.misalignment.tolist(),
            "n": self.options.n,
            "clipped_samples": self.clipped_samples,
            "outlier_samples": self.outlier_samples,
            "units": {
                "A": "count",
                "b": "count",
                "field": "count",
                "mgauss_per_count": MAG_MGAUSS_PER_COUNT,
                "counts_per_g": self.options.counts_per_g,
            },
            "options": asdict(self.options),
        }


@dataclass(frozen=True)
class Synthetic:
    mag: np.ndarray  # n x 3 int64 counts
    accel: np.ndarray  # n x 3 int64 counts
    heading_deg: np.ndarray  # n, true heading of the body +x axis
    truth: Truth


def _soft_iron(opts: SynthOptions, rng: np.random.Generator) -> np.ndarray:
    if opts.soft_iron is not None:
        return opts.soft_iron_matrix()
    if opts.axes is not None:
        axes = np.array(opts.axes, dtype=float)
    else:
        axes = np.exp(rng.uniform(0.0, np.log(opts.max_ratio), 3))
    axes = axes / np.cbrt(np.prod(axes))  # det W = 1: `field` stays the geometric-mean radius
    if opts.rotation == "none":
        return np.diag(axes)
    rot = frames.random_rotations(rng, 1)[0]
    return rot @ np.diag(axes) @ rot.T


# Stream of the random misalignment axis: a generator of its own (seeded by the
# seed and this tag) so that adding a misalignment changes no other draw.
_MISALIGNMENT_STREAM = 0x4D495341


def _misalignment(opts: SynthOptions) -> np.ndarray:
    """Q, the magnetometer's axes in the body frame: a rotation by misalignment_deg."""
    if opts.misalignment_deg == 0.0:
        return np.eye(3)
    if opts.misalignment_axis is not None:
        axis = np.array(opts.misalignment_axis, dtype=float)
    else:
        axis = np.random.default_rng((opts.seed, _MISALIGNMENT_STREAM)).normal(size=3)
    angle = np.radians(np.array([opts.misalignment_deg]))
    return frames.axis_angle(axis[None, :], angle)[0]


def _orientations(opts: SynthOptions, rng: np.random.Generator) -> np.ndarray:
    if opts.coverage == "sphere":
        return frames.random_rotations(rng, opts.n)
    return frames.tilted_rotations(rng, opts.n, MAX_TILT_DEG[opts.coverage])


def _to_int16(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rounded, clipped counts and a per-row flag of clipping."""
    rounded = np.round(values)
    clipped = np.any((rounded < INT16_MIN) | (rounded > INT16_MAX), axis=1)
    return np.clip(rounded, INT16_MIN, INT16_MAX).astype(np.int64), clipped


def generate(opts: SynthOptions) -> Synthetic:
    """A recording and its truth; the same options (seed included) give the same result."""
    opts.check()
    rng = np.random.default_rng(opts.seed)
    soft = _soft_iron(opts, rng)
    misalignment = _misalignment(opts)
    a = opts.field * soft
    if opts.misalignment_deg != 0.0:  # skipped at 0: A stays bit-identical to before
        a = a @ misalignment.T
    if opts.hard_iron is not None:
        b = np.array(opts.hard_iron, dtype=float)
    else:
        b = rng.uniform(-opts.max_hard_iron, opts.max_hard_iron, 3)
    rot = _orientations(opts, rng)
    rot_t = np.transpose(rot, (0, 2, 1))  # world -> body
    h_body = rot_t @ frames.field_direction(opts.inclination_deg)
    up_body = rot_t @ frames.UP
    mag = h_body @ a.T + b + rng.normal(0.0, opts.noise * opts.field, (opts.n, 3))
    n_out = round(opts.outliers * opts.n)
    spikes = rng.choice(opts.n, n_out, replace=False)
    spike_dirs = rng.normal(size=(n_out, 3))
    spike_dirs /= np.linalg.norm(spike_dirs, axis=1, keepdims=True)
    mag[spikes] += spike_dirs * rng.uniform(1.0, 3.0, (n_out, 1)) * opts.field
    accel = up_body * opts.counts_per_g
    accel += rng.normal(0.0, opts.accel_noise * opts.counts_per_g, (opts.n, 3))
    mag_i, mag_clip = _to_int16(mag)
    accel_i, accel_clip = _to_int16(accel)
    truth = Truth(
        a=a,
        b=b,
        field=float(opts.field),
        soft_iron=soft,
        clipped_samples=int(np.count_nonzero(mag_clip | accel_clip)),
        outlier_samples=n_out,
        options=opts,
        misalignment=misalignment,
    )
    return Synthetic(mag_i, accel_i, frames.heading_of(rot), truth)


def truth_path(csv_path: str | Path) -> Path:
    """OUT.csv -> OUT.truth.json (beside the recording)."""
    p = Path(csv_path)
    stem = p.name[: -len(".csv")] if p.name.endswith(".csv") else p.name
    return p.with_name(stem + ".truth.json")


def write(synthetic: Synthetic, csv_path: str | Path) -> Path:
    """Write the recording and its truth file; returns the truth file's path."""
    t = synthetic.truth
    columns = {
        "mx": synthetic.mag[:, 0],
        "my": synthetic.mag[:, 1],
        "mz": synthetic.mag[:, 2],
        "ax": synthetic.accel[:, 0],
        "ay": synthetic.accel[:, 1],
        "az": synthetic.accel[:, 2],
        "heading_deg": synthetic.heading_deg,
    }
    comments = [
        "ironfit synthetic recording (docs/CSV.md); truth in " + truth_path(csv_path).name,
        f"field {t.field:g} counts, seed {t.options.seed}, coverage {t.options.coverage}",
    ]
    write_recording(csv_path, columns, comments)
    out = truth_path(csv_path)
    out.write_text(json.dumps(t.to_json(), indent=2) + "\n", encoding="utf-8")
    return out


def random_suite(count: int, seed: int = 2024) -> list[SynthOptions]:
    """`count` random ellipsoids for engine agreement: axis ratios up to 3, hard iron up
    to +-20,000 counts, noise up to 1% of the field, every sample inside int16.

    With a det-1 soft iron of ratio <= 3 the longest axis is at most 3^(2/3) = 2.08
    x field, so a field of at most 5000 counts keeps |b| + axis + noise below 32,767.
    """
    rng = np.random.default_rng(seed)
    return [
        SynthOptions(
            n=int(rng.integers(200, 3001)),
            seed=int(rng.integers(1 << 31)),
            field=float(rng.uniform(1500.0, 5000.0)),
            inclination_deg=float(rng.uniform(-80.0, 80.0)),
            max_ratio=float(rng.uniform(1.0, 3.0)),
            max_hard_iron=20000.0,
            noise=float(rng.uniform(0.0, 0.01)),
        )
        for _ in range(count)
    ]
