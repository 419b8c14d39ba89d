"""The C engine (build/native/libironfit.so via ctypes) against the header and the reference."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ironfit import core, coverage, csvio, metrics, moments, reference, synth
from ironfit.status import Status

pytestmark = pytest.mark.usefixtures("core_lib")

REPO = Path(__file__).resolve().parents[2]
HEADER_DIR = REPO / "lib" / "ironfit" / "src"
AGREEMENT = 1e-4  # |b_c - b_ref| / field and ||A_c - A_ref||_F / ||A_ref||_F
SEED_SCALE = 0.080


# ---- the header, mirrored --------------------------------------------------------------


def layout_probe(tmp_path: Path) -> dict[str, int]:
    """sizeof and offsetof of every mirrored struct field, as the C compiler lays them out."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to check the struct layout")
    lines = []
    for ctype, struct in (
        ("ifit_moments", core.Moments),
        ("ifit_result", core.Result),
        ("ifit_cov", core.Cov),
        ("ifit_i96", core.I96),
        ("ifit_engine", core.Engine),
    ):
        lines.append(f'printf("{ctype} %zu\\n", sizeof({ctype}));')
        for name, *_ in struct._fields_:
            lines.append(f'printf("{ctype}.{name} %zu\\n", offsetof({ctype}, {name}));')
    src = tmp_path / "probe.c"
    src.write_text(
        '#include <stddef.h>\n#include <stdio.h>\n#include "ironfit.h"\n#include "ifit_engine.h"\n'
        "int main(void) {\n" + "\n".join(lines) + "\nreturn 0;\n}\n"
    )
    exe = tmp_path / "probe"
    subprocess.run([cc, "-std=c99", f"-I{HEADER_DIR}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {key: int(value) for key, value in (line.split() for line in out.splitlines())}


def test_structs_mirror_the_header(tmp_path):
    c_layout = layout_probe(tmp_path)
    for ctype, struct in (
        ("ifit_moments", core.Moments),
        ("ifit_result", core.Result),
        ("ifit_cov", core.Cov),
        ("ifit_i96", core.I96),
        ("ifit_engine", core.Engine),
    ):
        assert c_layout[ctype] == ctypes.sizeof(struct), ctype
        for name, *_ in struct._fields_:
            assert c_layout[f"{ctype}.{name}"] == getattr(struct, name).offset, f"{ctype}.{name}"


def test_status_and_model_names_match_the_host_tables():
    for status in Status:
        assert core.status_name(status) == status.wire_name
        assert core.status_message(status) == status.message
    assert core.status_name(len(Status)) == "unknown"
    for code, name in enumerate(core.MODEL_CODES):
        assert core.model_name(code) == name


def test_exponents_and_decimal_text():
    assert [core.exponent(i) for i in range(moments.MOM_COUNT)] == list(moments.EXPONENTS)
    for value in (0, 1, -1, 2**95 - 1, -(2**95), 65535 * 2**60, -12345678901234567890123):
        assert core.i96_to_decimal(value) == str(value)


# ---- moment sums: identical to the reference's exact integers -----------------------------


def core_sums(samples: np.ndarray) -> moments.MomentSums:
    m = core.CoreMoments()
    assert m.add_samples(samples) == Status.OK
    return m.sums()


def test_moments_identical_on_the_seed_recording(seed_path):
    raw = csvio.read_samples(seed_path, "6,7,8").raw_int16()
    assert core_sums(raw) == moments.moment_sums(raw)


def test_moments_identical_on_random_and_extreme_samples():
    rng = np.random.default_rng(11)
    samples = rng.integers(-32768, 32768, size=(5000, 3))
    assert core_sums(samples) == moments.moment_sums(samples)
    corners = np.array([[-32768, -32768, -32768], [32767, 32767, 32767], [-32768, 32767, 0]])
    full = np.tile(corners, (moments.MAX_N_BOARD // 3, 1))
    assert len(full) == moments.MAX_N_BOARD
    assert core_sums(full) == moments.moment_sums(full)


def test_merge_equals_one_pass_and_overflow_is_refused():
    rng = np.random.default_rng(12)
    a, b = rng.integers(-32768, 32768, size=(2, 700, 3))
    ma, mb = core.CoreMoments(), core.CoreMoments()
    ma.add_samples(a)
    mb.add_samples(b)
    assert ma.merge(mb) == Status.OK
    assert ma.sums() == moments.moment_sums(np.vstack([a, b]))
    big = core.CoreMoments()
    assert big.add_samples(np.zeros((moments.MAX_N_BOARD, 3), dtype=int)) == Status.OK
    assert big.add(1, 2, 3) == Status.OVERFLOW
    assert big.n == moments.MAX_N_BOARD
    assert big.fit("sphere").status == Status.OVERFLOW
    again = core.CoreMoments()
    again.add_samples(a)
    before = again.sums()
    assert again.merge(big) == Status.OVERFLOW
    assert again.sums() == before


# ---- fits: the core agrees with the reference ---------------------------------------------


def assert_agree(c, ref) -> None:
    assert (c.status, c.model) == (ref.status, ref.model)
    if ref.ok:
        agree = metrics.agreement(c, ref)
        assert agree.b <= AGREEMENT and agree.a_inv <= AGREEMENT, agree
        assert c.branch == ref.branch and c.reason == ref.reason


@pytest.mark.parametrize("model", ["sphere", "axis", "full", "planar", "auto"])
def test_core_agrees_with_the_reference_on_the_seed_recording(seed_path, model):
    samples = csvio.read_samples(seed_path, "6,7,8", SEED_SCALE)
    c = core.fit(samples.raw_int16(), model, SEED_SCALE)
    ref = reference.fit(samples.values, model)
    assert_agree(c, ref)
    assert c.ok and abs(c.coverage - ref.coverage) <= 1 / 72


def test_core_agrees_with_the_reference_on_200_random_ellipsoids():
    suite = synth.random_suite(200)
    assert max(o.max_ratio for o in suite) > 2.9 and max(o.noise for o in suite) > 0.009
    worst_b = worst_a = 0.0
    for opts in suite:
        s = synth.generate(opts)
        assert s.truth.clipped_samples == 0
        assert np.abs(s.truth.b).max() > 0.0
        for model in ("full", "auto"):
            c, ref = core.fit(s.mag, model), reference.fit(s.mag, model)
            assert_agree(c, ref)
            agree = metrics.agreement(c, ref)
            worst_b, worst_a = max(worst_b, agree.b), max(worst_a, agree.a_inv)
    assert worst_b <= AGREEMENT and worst_a <= AGREEMENT


@pytest.mark.parametrize(("model", "rotation"), [("axis", "none"), ("full", "random")])
def test_flattened_ellipsoid_branch_agrees(model, rotation):
    opts = synth.SynthOptions(
        n=2000, axes=(3, 3, 1), rotation=rotation, noise=0.003, field=4000, max_hard_iron=15000
    )
    mag = synth.generate(opts).mag
    c = core.fit(mag, model)
    assert c.branch == "frobenius"
    assert_agree(c, reference.fit(mag, model))


def level(n: int) -> np.ndarray:
    return synth.generate(synth.SynthOptions(n=n, coverage="yaw")).mag


def needle(n: int) -> np.ndarray:
    opts = synth.SynthOptions(n=n, axes=(25, 1, 1), rotation="none", noise=0.001, field=3000)
    return synth.generate(opts).mag


FAILURES = [
    (lambda: synth.generate(synth.SynthOptions(n=19)).mag, "full", Status.TOO_FEW),
    (lambda: synth.generate(synth.SynthOptions(n=5)).mag, "auto", Status.TOO_FEW),
    (lambda: level(9), "auto", Status.TOO_FEW),
    (lambda: np.tile([120, -40, 300], (50, 1)), "auto", Status.ALL_ALIKE),
    (lambda: np.tile([120, -40, 300], (50, 1)), "planar", Status.ALL_ALIKE),
    (lambda: np.outer(np.arange(-25, 25), [100, 30, -7]), "full", Status.COLLINEAR),
    (lambda: level(200), "axis", Status.COPLANAR),
    (lambda: needle(2000), "axis", Status.NOT_ELLIPSOID),
    (lambda: needle(2000), "full", Status.NOT_ELLIPSOID),
]


@pytest.mark.parametrize(("make", "model", "status"), FAILURES)
def test_failures_agree(make, model, status):
    mag = make()
    c, ref = core.fit(mag, model), reference.fit(mag, model)
    assert c.status == ref.status == status.wire_name
    assert (c.model, c.reason) == (ref.model, ref.reason)
    assert c.message == ref.message
    numbers = [*c.a_inv.ravel(), *c.b, c.field, c.residual_rms, c.coverage]
    assert numbers == [0.0] * len(numbers)


def test_auto_picks_the_same_model_and_residuals():
    for opts in (
        synth.SynthOptions(n=800, axes=(1, 1, 1)),
        synth.SynthOptions(n=800, axes=(1.4, 1, 0.8), rotation="none"),
        synth.SynthOptions(n=800, max_ratio=2.0),
        synth.SynthOptions(n=300, coverage="yaw"),
    ):
        mag = synth.generate(opts).mag
        c, ref = core.fit(mag, "auto"), reference.fit(mag, "auto")
        assert_agree(c, ref)
        assert c.model_residuals.keys() == ref.model_residuals.keys()
        for name, r in ref.model_residuals.items():
            assert c.model_residuals[name] == pytest.approx(r, rel=1e-3)


# ---- apply and coverage -----------------------------------------------------------------


def test_apply_is_the_calibration_in_float32():
    mag = synth.generate(synth.SynthOptions(n=300, max_ratio=2.0)).mag
    m = core.CoreMoments()
    m.add_samples(mag)
    raw = m.fit("full")
    h_core = core.apply(raw, mag)
    assert np.allclose(h_core, core.fit(mag, "full").calibrate(mag), rtol=0, atol=1e-5)
    assert np.allclose(np.linalg.norm(h_core, axis=1), 1.0, atol=0.05)


def test_bins_match_the_python_coverage_module():
    rng = np.random.default_rng(13)
    h = rng.normal(size=(5000, 3)).astype(np.float32).astype(float)
    axes = np.vstack([np.eye(3), -np.eye(3), [[0.0, 0.0, 0.0]]])
    for v in np.vstack([h, axes]):
        assert core.cov_bin(v) == coverage.bins(v[None, :])[0]
    cov = core.CoreCoverage.empty()
    cov.add(h[:40])
    assert cov.count() == len(np.unique(coverage.bins(h[:40])))
    assert cov.fraction("full") == pytest.approx(coverage.coverage_fraction(h[:40]))
    assert cov.fraction("planar") == pytest.approx(coverage.coverage_fraction(h[:40], True))


# ---- the CLI with --engine c --------------------------------------------------------------


def test_cli_engine_c_on_the_seed(cli, seed_path):
    args = ("fit", seed_path, "--scale", "0.080", "--model", "full", "--json")
    c, ref = cli(*args, "--engine", "c"), cli(*args)
    assert c.code == ref.code == 0
    oc, oref = c.json(), ref.json()
    assert oc["engine"] == "c" and oref["engine"] == "numpy"
    field = oref["field"]
    assert np.linalg.norm(np.subtract(oc["b"], oref["b"])) <= AGREEMENT * field
    a_ref = np.array(oref["A_inv"])
    assert np.linalg.norm(np.array(oc["A_inv"]) - a_ref) <= AGREEMENT * np.linalg.norm(a_ref)


def test_cli_engine_c_overflow(cli, tmp_path):
    rows = np.random.default_rng(3).integers(-3000, 3000, size=(moments.MAX_N_BOARD + 1, 3))
    path = tmp_path / "big.csv"
    path.write_text("mx,my,mz\n" + "\n".join(f"{x},{y},{z}" for x, y, z in rows.tolist()) + "\n")
    run = cli("fit", "big.csv", "--engine", "c", "--json")
    obj = run.json()
    assert run.code == 1 and obj["status"] == "overflow" and obj["n"] == moments.MAX_N_BOARD + 1
    assert obj["message"] == Status.OVERFLOW.message
    assert obj["A_inv"] == [[0.0] * 3] * 3
    assert cli("fit", "big.csv", "--json").json()["status"] == "ok"  # the reference has no limit


# ---- the board's collection (ifit_engine) -------------------------------------------------


def test_the_boards_coverage_limit_is_the_headers():
    header = (HEADER_DIR / "ifit_device.h").read_text(encoding="utf-8")
    match = re.search(r"#define IFIT_DEV_COV_MIN ([0-9.]+)f", header)
    assert match and float(match.group(1)) == coverage.BOARD_COVERAGE_MIN


def test_the_ellipsoid_stage_size_is_the_headers():
    header = (HEADER_DIR / "ifit_engine.h").read_text(encoding="utf-8")
    match = re.search(r"#define IFIT_ELL_STAGE_FLOATS (\d+)", header)
    assert match and int(match.group(1)) == core.ELL_STAGE_FLOATS


def test_the_warm_up_length_is_the_headers():
    header = (HEADER_DIR / "ifit_engine.h").read_text(encoding="utf-8")
    every = re.search(r"#define IFIT_ENG_ESTIMATE_EVERY (\d+)u", header)
    warm = re.search(r"#define IFIT_ENG_WARM_UP_N \((\d+)u \* IFIT_ENG_ESTIMATE_EVERY\)", header)
    assert every and warm
    assert int(warm.group(1)) * int(every.group(1)) == core.ENG_WARM_UP_N


def test_the_ellipsoid_anchor_keeps_the_spikes_off_an_elongated_ellipsoid():
    """On a 3:3:1 ellipsoid the sphere band spans the whole shell and takes the spikes that
    land in it; the Mega's engine (the ALS build) gates about its ellipsoid anchor
    (docs/MODELS.md, "Outlier gate") and keeps nearly all of them out."""
    opts = {"n": 3000, "seed": 5, "noise": 0.005, "axes": (3.0, 3.0, 1.0)}
    clean = synth.generate(synth.SynthOptions(**opts))
    spiky = synth.generate(synth.SynthOptions(**opts, outliers=0.01))
    spikes = set(np.flatnonzero((spiky.mag != clean.mag).any(axis=1)).tolist())
    t = spiky.truth
    leaked, err = {}, {}
    for ell in (False, True):
        run = core.engine_collect(spiky.mag, "full", als=ell)
        assert set(run.gated) <= spikes  # no clean sample lost
        leaked[ell] = len(set(run.rows) & spikes)
        r = run.result
        err[ell] = metrics.worst_direction_error_deg(
            np.array(r.a_inv).reshape(3, 3), np.array(r.b), t.a, t.b)
    assert leaked[True] <= 2 and leaked[False] >= 10  # measured: 0 and 14 of 30
    assert err[True] < 0.2 and err[False] > 2.0  # measured: 0.045 and 7.7 degrees


def test_engine_collection_gates_spikes_for_the_sensor_only():
    """The engine as the board runs it: a sensor collection keeps spikes out of its sums
    (docs/MODELS.md, "Outlier gate"), a host collection takes every sample, and without
    spikes both are the core's plain fit of all samples."""
    clean = synth.generate(synth.SynthOptions(n=2000, seed=12, noise=0.005))
    spiky = synth.generate(synth.SynthOptions(n=2000, seed=12, noise=0.005, outliers=0.01))
    host = core.engine_collect(spiky.mag, "full", source="host")
    sensor = core.engine_collect(spiky.mag, "full", source="sensor")
    assert (host.taken, host.gated, host.dropped) == (2000, (), 0)
    assert sensor.dropped == core.ENG_WARM_UP_N  # the warm-up found the anchor
    assert sensor.taken + len(sensor.gated) + sensor.dropped == 2000
    # the rows summed: after the warm-up, the gated ones left out
    expected = [r for r in range(core.ENG_WARM_UP_N, 2000) if r not in set(sensor.gated)]
    assert list(sensor.rows) == expected
    assert moments.moment_sums(spiky.mag[list(sensor.rows)]) == sensor.sums
    assert host.rows == tuple(range(2000))
    spikes = set(np.flatnonzero((spiky.mag != clean.mag).any(axis=1)).tolist())
    assert len(spikes) == spiky.truth.outlier_samples == 20
    assert set(sensor.gated) <= spikes  # no clean sample lost
    assert len(sensor.gated) >= 10  # most spikes (some land inside the band)
    t = spiky.truth
    err = {
        name: metrics.worst_direction_error_deg(
            np.array(run.result.a_inv).reshape(3, 3), np.array(run.result.b), t.a, t.b
        )
        for name, run in (("host", host), ("sensor", sensor))
    }
    assert err["sensor"] < 2.0 < err["host"]
    plain = core.engine_collect(clean.mag, "full")
    after = clean.mag[core.ENG_WARM_UP_N :]  # what the warm-up leaves
    assert plain.gated == () and plain.sums == moments.moment_sums(after)
    reference_fit = core.fit(after, "full")
    np.testing.assert_array_equal(np.array(plain.result.b), np.float32(reference_fit.b))

