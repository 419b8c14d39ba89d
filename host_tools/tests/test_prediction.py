"""The predicted worst-direction error (docs/MODELS.md, "Predicted error"): the host's
computation is the C core's, and the figure means what it says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ironfit import als, core, metrics, prediction, reference, synth
from ironfit.coverage import BOARD_COVERAGE_MIN
from ironfit.moments import moment_sums

HEADER_DIR = Path(__file__).resolve().parents[2] / "lib" / "ironfit" / "src"


def _data(coverage: str, seed: int, noise: float = 0.005, n: int = 600) -> np.ndarray:
    options = synth.SynthOptions(n=n, seed=seed, field=3000, noise=noise, coverage=coverage,
                                 rotation="random", axes=(1.3, 1.0, 0.8), max_hard_iron=5000)
    return np.round(synth.generate(options).mag)


@pytest.mark.usefixtures("core_lib")
@pytest.mark.parametrize("coverage", ["sphere", "hemisphere", "band"])
@pytest.mark.parametrize("model", ["sphere", "axis", "full"])
def test_the_host_computes_the_cores_figure_for_the_cores_calibration(coverage, model):
    m = _data(coverage, 3)
    c = core.fit(m, model)
    assert c.ok and c.error_deg > 0
    host = prediction.predicted_error_deg(m, model, c.a_inv, c.b)
    assert host == pytest.approx(c.error_deg, rel=2e-3)
    # the numpy engine's own fit, its own figure: the same to the fits' difference
    assert reference.fit(m, model).error_deg == pytest.approx(c.error_deg, rel=5e-3)


@pytest.mark.usefixtures("core_lib")
def test_planar_too():
    m = _data("yaw", 4)
    c = core.fit(m, "planar")
    assert c.ok
    assert prediction.predicted_error_deg(m, "planar", c.a_inv, c.b) == pytest.approx(
        c.error_deg, rel=2e-3
    )


@pytest.mark.usefixtures("core_lib")
@pytest.mark.parametrize("model", ["sphere", "axis", "full"])
def test_with_the_noise_correction_from_samples_or_sums(model):
    m = _data("band", 5, noise=0.01)
    c = core.fit(m, model, als=True)
    fit = als.fit(moment_sums(m.astype(int)), model)
    assert fit.noise_plausible and fit.noise_var > 0
    from_sums = fit.result.error_deg
    from_samples = prediction.predicted_error_deg(
        m, model, fit.result.a_inv, fit.result.b, fit.noise_var
    )
    assert from_sums == pytest.approx(from_samples, rel=1e-9)
    assert from_sums == pytest.approx(c.error_deg, rel=5e-3)


def test_it_tracks_the_actual_error_and_falls_with_more_samples():
    """Median over seeds: about the actual worst-direction error on the whole sphere, and
    half of it with four times the samples."""
    ratios, preds = [], {}
    for n in (500, 2000):
        got = []
        for seed in range(8):
            s = synth.generate(synth.SynthOptions(n=n, seed=seed, noise=0.01, rotation="random",
                                                  axes=(1.3, 1.0, 0.8)))
            r = reference.fit(s.mag, "full")
            err = metrics.worst_direction_error_deg(r.a_inv, r.b, s.truth.a, s.truth.b)
            got.append(r.error_deg)
            ratios.append(err / r.error_deg)
        preds[n] = float(np.median(got))
    assert 0.7 < float(np.median(ratios)) < 1.5
    assert preds[2000] / preds[500] == pytest.approx(0.5, abs=0.08)


def test_extreme_units_give_the_same_figure():
    m = _data("sphere", 6)
    r = reference.fit(m, "full")
    for scale in (1e-200, 1e200):
        scaled = reference.fit(m * scale, "full")
        assert scaled.error_deg == pytest.approx(r.error_deg, rel=1e-9)


def test_the_boards_rule_is_the_headers():
    header = (HEADER_DIR / "ifit_device.h").read_text(encoding="utf-8")

    def limit(name: str) -> float:
        match = re.search(rf"#define {name} ([0-9.]+)f", header)
        assert match, name
        return float(match.group(1))

    assert limit("IFIT_DEV_COV_MIN") == BOARD_COVERAGE_MIN
    assert limit("IFIT_DEV_ERR_PARTIAL_DEG") == prediction.BOARD_ERROR_PARTIAL_DEG
    assert limit("IFIT_DEV_ERR_MAX_DEG") == prediction.BOARD_ERROR_MAX_DEG
    gated = re.search(r"#define IFIT_DEV_PARTIAL_GATED_MAX (\d+)u", header)
    assert gated and int(gated.group(1)) == prediction.BOARD_PARTIAL_GATED_MAX


@pytest.mark.parametrize(
    ("coverage", "error_deg", "als_on", "gated", "rejected", "refusal"),
    [
        (0.9, 0.1, False, 0, False, None),
        (0.9, 2.99, True, 0, False, None),
        (0.9, 3.0, False, 0, False, "uncertain"),
        (0.9, float("nan"), True, 0, False, "uncertain"),
        (0.4, 0.1, False, 0, False, "coverage"),  # no ALS: partial coverage is never enough
        (0.4, 0.3, True, 0, False, None),  # ALS: the data fix it
        (0.4, 0.3, True, 4, False, None),
        (0.4, 0.3, True, 5, False, "coverage"),  # ... but not after spikes
        (0.4, 0.3, True, 0, True, "coverage"),  # ... nor uncorrected (estimate rejected)
        (0.9, 0.3, True, 0, True, "uncertain"),  # that one at any coverage
        (0.9, 0.3, False, 0, True, "uncertain"),  # (without ALS: auto's from its residual)
        (0.9, 0.3, True, 500, False, None),  # (nor, on the whole sphere, the gate's count)
        (0.4, 0.3125, True, 0, False, "coverage"),
        (0.4, 5.0, True, 0, False, "coverage"),  # the turn comes first
    ],
)
def test_the_boards_rule(coverage, error_deg, als_on, gated, rejected, refusal):
    assert prediction.board_refusal(coverage, error_deg, als_on, gated, rejected) == refusal
