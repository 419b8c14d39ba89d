"""The C core (lib/ironfit, float32) through ctypes: the firmware's own numerics on the host.

Loads build/native/libironfit.so (`make core-lib`); the environment variable
IRONFIT_CORE_LIB names another file. The structs below mirror
lib/ironfit/src/ironfit.h field for field (a test compiles a probe against
the header and compares every offset).
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import CoreLibraryError
from .moments import MOM_COUNT, MomentSums, as_int16_samples
from .result import BRANCH_FROBENIUS, BRANCH_LG, MODEL_CHOICES, FitResult, failed
from .status import Status

ENGINE = "c"
REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_LIBRARY = REPO_ROOT / "build" / "native" / "libironfit.so"
# The same core built with IFIT_ALS (ironfit.h): ifit_fit removes the noise bias
# (docs/MODELS.md, "Noise-bias correction") in the board's float32; not in the firmware yet.
ALS_LIBRARY = REPO_ROOT / "build" / "native" / "libironfit_als.so"
LIBRARY_ENV = "IRONFIT_CORE_LIB"

MODEL_CODES = {name: code for code, name in enumerate(MODEL_CHOICES)}  # IFIT_MODEL_*
REASONS = ("requested", "coplanar", "bic")  # IFIT_REASON_*
BRANCHES = (BRANCH_LG, BRANCH_FROBENIUS)  # IFIT_BRANCH_*
COV_BINS = 72
NO_BIN = 0xFF


class I96(ctypes.Structure):
    """ifit_i96: 96-bit two's complement, w[0] least significant."""

    _fields_ = [("w", ctypes.c_uint32 * 3)]

    def to_int(self) -> int:
        raw = self.w[0] | (self.w[1] << 32) | (self.w[2] << 64)
        return raw - (1 << 96) if raw >> 95 else raw


class Moments(ctypes.Structure):
    """ifit_moments (fields private to the core: read them with ifit_mom_get)."""

    _fields_ = [
        ("n", ctypes.c_uint16),
        ("refused", ctypes.c_uint8),
        ("reserved", ctypes.c_uint8),
        ("s1", ctypes.c_int32 * 3),
        ("s2", ctypes.c_int64 * 6),
        ("s3", ctypes.c_int64 * 10),
        ("s4", I96 * 15),
    ]


class Result(ctypes.Structure):
    """ifit_result."""

    _fields_ = [
        ("status", ctypes.c_uint8),
        ("model", ctypes.c_uint8),
        ("reason", ctypes.c_uint8),
        ("branch", ctypes.c_uint8),
        ("n", ctypes.c_uint16),
        ("noise_rejected", ctypes.c_uint8),  # the noise estimate was implausible (ironfit.h)
        ("reserved", ctypes.c_uint8),
        ("a_inv", ctypes.c_float * 9),
        ("b", ctypes.c_float * 3),
        ("field", ctypes.c_float),
        ("residual_rms", ctypes.c_float),
        ("coverage", ctypes.c_float),
        ("error_deg", ctypes.c_float),
        ("model_residual", ctypes.c_float * 3),
    ]


class Cov(ctypes.Structure):
    """ifit_cov: one bit per direction bin."""

    _fields_ = [("bits", ctypes.c_uint8 * ((COV_BINS + 7) // 8))]


class Engine(ctypes.Structure):
    """ifit_engine (ifit_engine.h): the board's collection, read-only here."""

    _fields_ = [
        ("state", ctypes.c_uint8),
        ("model", ctypes.c_uint8),
        ("source", ctypes.c_uint8),
        ("result_model", ctypes.c_uint8),
        ("anchor_model", ctypes.c_uint8),
        ("drift_hits", ctypes.c_uint8),
        ("target_n", ctypes.c_uint16),
        ("anchor_c", ctypes.c_int16 * 3),
        ("drift_c", ctypes.c_int16 * 3),
        ("anchor_r", ctypes.c_uint16),
        ("gated", ctypes.c_uint16),
        ("residual", ctypes.c_float),
        ("gate_run", ctypes.c_uint8),
        ("gate_lo", ctypes.c_uint8),
        ("gate_hi", ctypes.c_uint8),
        ("warming", ctypes.c_uint8),
        ("cov", Cov),
        ("mom", Moments),
    ]


# IFIT_ELL_STAGE_FLOATS (ifit_engine.h): the staged estimate's storage, opaque here
ELL_STAGE_FLOATS = 144


class EllStage(ctypes.Union):
    """The engine's ell_stage: floats, aligned as a pointer."""

    _fields_ = [("f", ctypes.c_float * ELL_STAGE_FLOATS), ("align", ctypes.c_void_p)]


class EngineEllipsoid(Engine):
    """ifit_engine of a core built with IFIT_ENG_ELLIPSOID_GATE (the Mega's, the host's
    ALS build): the ellipsoid anchor's fields follow the sums."""

    _fields_ = [
        ("ell", ctypes.c_float * 12),
        ("ell_lo2", ctypes.c_float),
        ("ell_hi2", ctypes.c_float),
        ("ell_step", ctypes.c_uint8),
        ("ell_stage", EllStage),
    ]


# ifit_engine.h: sources, and what ifit_engine_add answers
ENG_SOURCES = {"sensor": 0, "host": 1}
ENG_OK, ENG_SKIPPED, ENG_TARGET, ENG_GATED = 0, 4, 5, 6
ENG_FIT_WORK_BYTES = 160  # IFIT_FIT_WORK_BYTES (ironfit.h)
# IFIT_ENG_WARM_UP_N (ifit_engine.h): the samples a sensor collection takes first to find
# its outlier gate's anchor, then drops (docs/MODELS.md, "Outlier gate")
ENG_WARM_UP_N = 64

_FLOAT3 = ctypes.c_float * 3
_P_FLOAT = ctypes.POINTER(ctypes.c_float)
_u8, _i16 = ctypes.c_uint8, ctypes.c_int16
_SIGNATURES = {
    # name: (restype, argtypes)
    "ifit_status_name": (ctypes.c_char_p, [_u8]),
    "ifit_status_message": (ctypes.c_char_p, [_u8]),
    "ifit_model_name": (ctypes.c_char_p, [_u8]),
    "ifit_mom_init": (None, [ctypes.POINTER(Moments)]),
    "ifit_mom_add": (_u8, [ctypes.POINTER(Moments), _i16, _i16, _i16]),
    "ifit_mom_merge": (_u8, [ctypes.POINTER(Moments), ctypes.POINTER(Moments)]),
    "ifit_mom_get": (_u8, [ctypes.POINTER(Moments), _u8, ctypes.POINTER(I96)]),
    "ifit_mom_exponent": (_u8, [_u8, ctypes.POINTER(_u8)]),
    "ifit_i96_to_dec": (_u8, [ctypes.POINTER(I96), ctypes.c_char_p]),
    "ifit_fit": (_u8, [ctypes.POINTER(Moments), _u8, ctypes.POINTER(Result)]),
    "ifit_apply": (_u8, [ctypes.POINTER(Result), _P_FLOAT, _P_FLOAT]),
    "ifit_cov_init": (None, [ctypes.POINTER(Cov)]),
    "ifit_cov_bin": (_u8, [_P_FLOAT]),
    "ifit_cov_add": (_u8, [ctypes.POINTER(Cov), _P_FLOAT]),
    "ifit_cov_count": (_u8, [ctypes.POINTER(Cov)]),
    "ifit_cov_sector_count": (_u8, [ctypes.POINTER(Cov)]),
    "ifit_cov_fraction": (ctypes.c_float, [ctypes.POINTER(Cov), _u8]),
    "ifit_engine_init": (None, [ctypes.POINTER(Engine)]),
    "ifit_engine_start": (_u8, [ctypes.POINTER(Engine), _u8, ctypes.c_uint16, _u8]),
    "ifit_engine_add": (_u8, [ctypes.POINTER(Engine), _i16, _i16, _i16, _u8]),
    "ifit_engine_stop": (_u8, [ctypes.POINTER(Engine), ctypes.POINTER(Result), ctypes.c_void_p]),
}


def library_path() -> Path:
    override = os.environ.get(LIBRARY_ENV)
    return Path(override) if override else DEFAULT_LIBRARY


@lru_cache(maxsize=4)
def _load(path: Path) -> ctypes.CDLL:
    if not path.is_file():
        raise CoreLibraryError(
            f"the C core library {path} is missing: build it with `make core-lib` "
            f"(or point {LIBRARY_ENV} at a build of lib/ironfit)"
        )
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise CoreLibraryError(f"cannot load the C core library {path}: {exc}") from None
    for name, (restype, argtypes) in _SIGNATURES.items():
        try:
            func = getattr(lib, name)
        except AttributeError:
            raise CoreLibraryError(
                f"{path} has no function {name}: rebuild it with `make core-lib`"
            ) from None
        func.restype = restype
        func.argtypes = argtypes
    return lib


def library(als: bool = False) -> ctypes.CDLL:
    """The loaded core (CoreLibraryError with a `make core-lib` hint if it is missing);
    als: its build as the Mega's (IFIT_ALS and the outlier gate's ellipsoid anchor)."""
    return _load(ALS_LIBRARY if als else library_path())


def _text(raw: bytes | None) -> str:
    return raw.decode("ascii") if raw else ""


def status_name(code: int) -> str:
    return _text(library().ifit_status_name(code))


def status_message(code: int) -> str:
    return _text(library().ifit_status_message(code))


def model_name(code: int) -> str:
    return _text(library().ifit_model_name(code))


def exponent(index: int) -> tuple[int, int, int]:
    abc = (_u8 * 3)()
    library().ifit_mom_exponent(index, abc)
    return abc[0], abc[1], abc[2]


def i96_to_decimal(value: int) -> str:
    """The core's decimal text of a 96-bit integer."""
    v = I96()
    raw = value & ((1 << 96) - 1)
    for i in range(3):
        v.w[i] = (raw >> (32 * i)) & 0xFFFFFFFF
    buf = ctypes.create_string_buffer(40)
    length = library().ifit_i96_to_dec(ctypes.byref(v), buf)
    return buf.raw[:length].decode("ascii")


def sums_of(raw: Moments) -> MomentSums:
    """The exact sums an ifit_moments holds (ifit_mom_get of each)."""
    lib, out = library(), I96()
    values = []
    for index in range(MOM_COUNT):
        lib.ifit_mom_get(ctypes.byref(raw), index, ctypes.byref(out))
        values.append(out.to_int())
    return MomentSums(int(raw.n), tuple(values))


class CoreMoments:
    """An ifit_moments owned by Python."""

    def __init__(self, als: bool = False) -> None:
        self._lib = library(als)
        self.raw = Moments()
        self._lib.ifit_mom_init(ctypes.byref(self.raw))

    @property
    def n(self) -> int:
        return int(self.raw.n)

    def add(self, x: int, y: int, z: int) -> Status:
        return Status(self._lib.ifit_mom_add(ctypes.byref(self.raw), x, y, z))

    def add_samples(self, samples: np.ndarray) -> Status:
        """Adds every row (int16 counts); stops at and returns the first refusal."""
        add, ref = self._lib.ifit_mom_add, ctypes.byref(self.raw)
        for x, y, z in as_int16_samples(samples).tolist():
            status = add(ref, x, y, z)
            if status != Status.OK:
                return Status(status)
        return Status.OK

    def merge(self, other: CoreMoments) -> Status:
        return Status(self._lib.ifit_mom_merge(ctypes.byref(self.raw), ctypes.byref(other.raw)))

    def get(self, index: int) -> int:
        out = I96()
        self._lib.ifit_mom_get(ctypes.byref(self.raw), index, ctypes.byref(out))
        return out.to_int()

    def sums(self) -> MomentSums:
        return sums_of(self.raw)

    def fit(self, model: str = "auto") -> Result:
        """The raw ifit_result of ifit_fit (coverage left 0 by the core)."""
        out = Result()
        self._lib.ifit_fit(ctypes.byref(self.raw), MODEL_CODES[model], ctypes.byref(out))
        return out


def apply(result: Result, samples: np.ndarray) -> np.ndarray:
    """ifit_apply on every row (input units): h in float32, returned as n x 3 float64."""
    lib = library()
    m, h = _FLOAT3(), _FLOAT3()
    out = np.empty((len(samples), 3))
    ref = ctypes.byref(result)
    for i, row in enumerate(np.asarray(samples, dtype=float).tolist()):
        m[0], m[1], m[2] = row
        lib.ifit_apply(ref, m, h)
        out[i] = h[0], h[1], h[2]
    return out


def cov_bin(h: np.ndarray) -> int:
    return int(library().ifit_cov_bin(_FLOAT3(*[float(v) for v in h])))


@dataclass
class CoreCoverage:
    """An ifit_cov owned by Python."""

    raw: Cov

    @classmethod
    def empty(cls) -> CoreCoverage:
        cov = cls(Cov())
        library().ifit_cov_init(ctypes.byref(cov.raw))
        return cov

    def add(self, h: np.ndarray) -> None:
        lib, ref = library(), ctypes.byref(self.raw)
        vec = _FLOAT3()
        for row in np.asarray(h, dtype=float).reshape(-1, 3).tolist():
            vec[0], vec[1], vec[2] = row
            lib.ifit_cov_add(ref, vec)

    def count(self) -> int:
        return int(library().ifit_cov_count(ctypes.byref(self.raw)))

    def sector_count(self) -> int:
        return int(library().ifit_cov_sector_count(ctypes.byref(self.raw)))

    def fraction(self, model: str) -> float:
        return float(library().ifit_cov_fraction(ctypes.byref(self.raw), MODEL_CODES[model]))


@dataclass(frozen=True)
class EngineRun:
    """One collection through the board's engine: its result and what it took."""

    result: Result  # ifit_engine_stop's, coverage the board's running estimate
    sums: MomentSums  # the exact sums of the samples taken
    gated: tuple[int, ...]  # rows the outlier gate kept out (sensor collections only)
    dropped: int  # rows the warm-up took and dropped (sensor collections: ENG_WARM_UP_N)
    rows: tuple[int, ...]  # the rows in the sums, in order

    @property
    def taken(self) -> int:
        return self.sums.n


def engine_collect(
    samples: np.ndarray,
    model: str = "auto",
    source: str = "sensor",
    target: int = 0,
    als: bool = False,
) -> EngineRun:
    """Collect int16 samples as the board does (ifit_engine: its outlier gate for a sensor
    collection, its running coverage), then solve: the firmware's path from sample to fit.
    `target`: stop once that many are taken, as `cal start MODEL N` does (0: all);
    `als`: with the core built as the Mega's, IFIT_ALS and the outlier gate's ellipsoid
    anchor (docs/MODELS.md, "Outlier gate")."""
    lib = library(als)
    engine = EngineEllipsoid() if als else Engine()
    ref = ctypes.byref(engine)
    lib.ifit_engine_init(ref)
    if lib.ifit_engine_start(ref, MODEL_CODES[model], target, ENG_SOURCES[source]) != ENG_OK:
        raise ValueError(f"the engine refused model {model!r} from {source!r}")
    add, gated, rows, fed = lib.ifit_engine_add, [], [], 0
    for row, (x, y, z) in enumerate(as_int16_samples(samples).tolist()):
        status = add(ref, x, y, z, 0)
        fed = row + 1
        n = engine.mom.n
        if n == 0:
            rows.clear()  # the warm-up started the sums over
        elif n == len(rows) + 1:
            rows.append(row)  # taken
        if status == ENG_TARGET:
            break  # the target, or full sums (65,535 samples): the board stops there too
        if status == ENG_GATED:
            gated.append(row)
    out = Result()
    work = ctypes.create_string_buffer(ENG_FIT_WORK_BYTES)
    lib.ifit_engine_stop(ref, ctypes.byref(out), work)
    sums = sums_of(engine.mom)
    assert sums.n == len(rows), "the engine's count and the rows taken disagree"
    return EngineRun(out, sums, tuple(gated), fed - len(rows) - len(gated), tuple(rows))


def fit(
    samples: np.ndarray, model: str = "auto", scale: float = 1.0, als: bool = False
) -> FitResult:
    """Fit int16 samples (raw counts) with the core; results in input units (counts x scale).
    `als`: with the IFIT_ALS build of the core (the noise-bias correction).

    The core fits the raw counts; a uniform scale changes no direction, so
    A_inv / scale and b * scale are exactly the fit of the scaled samples.
    Coverage: every sample calibrated by ifit_apply and binned by ifit_cov_add.
    """
    if model not in MODEL_CODES:
        raise ValueError(f"unknown model {model!r}")
    moments = CoreMoments(als)
    status = moments.add_samples(samples)
    if status != Status.OK:
        return FitResult(
            status=status.wire_name,
            model=model,
            engine=ENGINE,
            n=len(samples),
            message=status_message(status),
        )
    raw = moments.fit(model)
    coverage = 0.0
    if raw.status == Status.OK:
        cov = CoreCoverage.empty()
        cov.add(apply(raw, samples))
        coverage = cov.fraction(model_name(raw.model))
    return _to_result(raw, scale, coverage)


def _to_result(raw: Result, scale: float, coverage: float) -> FitResult:
    model = model_name(raw.model)
    if raw.status == Status.OK and not math.isfinite(raw.error_deg):
        # a degenerate weak direction (the board refuses such a fit as `uncertain`)
        return failed(Status.NUMERIC, model, ENGINE, int(raw.n))
    residuals = {}
    if raw.reason == REASONS.index("bic"):
        residuals = {m: float(r) for m, r in zip(("sphere", "axis", "full"), raw.model_residual)}
    return FitResult(
        status=status_name(raw.status),
        model=model,
        engine=ENGINE,
        n=int(raw.n),
        a_inv=np.array(raw.a_inv, dtype=float).reshape(3, 3) / scale,
        b=np.array(raw.b, dtype=float) * scale,
        field=float(raw.field) * scale,
        residual_rms=float(raw.residual_rms),
        coverage=coverage,
        error_deg=float(raw.error_deg),
        branch=BRANCHES[raw.branch] if raw.branch < len(BRANCHES) else str(raw.branch),
        reason=REASONS[raw.reason] if raw.reason < len(REASONS) else str(raw.reason),
        model_residuals=residuals,
        message=status_message(raw.status),
    )
