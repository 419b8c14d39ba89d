"""End to end: the noise-bias correction (ALS) in the firmware, as a user meets it.

The Mega firmware is built with IFIT_ALS (ironfit.h: on by default for AVRs with more
than 64 KB of flash), the Uno's without (its flash), and the Uno's ironfit-als image
with it in place of MotionCal mode. All three run here whatever IRONFIT_E2E_BOARDS
names, since the difference between them is the point; the suite runs when the
end-to-end tests do (`make test-e2e`).
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_e2e_support import (
    BOARDS,
    FIRMWARE_DIR,
    SKIPPED,
    SimBoard,
    board_sums,
    event,
    need,
    pump,
    sim_board,
    synthetic,
)

from ironfit import als, metrics, prediction, reference, simulator, synth
from ironfit.commands.verify import AGREEMENT
from ironfit.coverage import BOARD_COVERAGE_MIN

FIT_ALS = {"uno": False, "mega": True, "uno-als": True}  # image -> its fits remove the bias
each_firmware = pytest.mark.parametrize(
    "board", [SKIPPED] if BOARDS == (SKIPPED,) else list(FIT_ALS)
)


def elf(image: str) -> Path:
    """build/avr/BOARD/ironfit[-als].elf, checked as the other e2e firmware is."""
    board, _, variant = image.partition("-")
    path = FIRMWARE_DIR / board / f"ironfit{'-' + variant if variant else ''}.elf"
    need(board)  # the simulator and the board's own image
    if not path.is_file():
        pytest.fail(f"{path} not built (make test-e2e builds it)")
    return path


def cli_env(image: str) -> dict[str, str]:
    return {simulator.FIRMWARE_ENV: str(elf(image))}


def on_board(image: str, **options: object) -> AbstractContextManager[SimBoard]:
    return sim_board(image.partition("-")[0], firmware=elf(image), **options)


def refused(cli, image: str, path: Path, samples: int) -> dict:
    """`ironfit calibrate` of the recording at `path` to `samples` taken, which the board
    must refuse (exit status 1, `invalid_cal`): the JSON it printed."""
    run = cli("calibrate", "--port", f"sim:{path}", "--samples", str(samples), "--json",
              env=cli_env(image))
    assert run.code == 1, run.out + run.err
    d = run.json()
    assert d["status"] == "invalid_cal", d
    return d


@each_firmware
def test_info_says_which_fit_the_firmware_runs(board, cli):
    run = cli("info", "--port", "sim", "--json", env=cli_env(board))
    assert run.code == 0, run.err
    assert run.json()["board"] == board.partition("-")[0]
    assert run.json()["als"] is FIT_ALS[board]


@each_firmware
def test_calibrate_says_whether_the_board_removed_the_noise_bias(board, cli, tmp_path):
    rec = synthetic(tmp_path, n=600, seed=6)
    port = f"sim:{rec.path}"
    run = cli("calibrate", "--port", port, "--samples", "400", "--json", env=cli_env(board))
    assert run.code == 0, run.err
    assert run.json()["als"] is FIT_ALS[board]
    text = cli("calibrate", "--port", port, "--samples", "400", env=cli_env(board))
    assert ("solved on the board with ALS" in text.out) is FIT_ALS[board], text.out


@each_firmware
def test_verify_judges_each_firmware_against_its_own_reference(board, cli, tmp_path):
    # 3 % noise: the correction moves the fit by far more than verify's limit, so a
    # board judged against the other reference would be a mismatch (`full` by name: auto
    # has a correction of its own, docs/MODELS.md, which comes close to ALS's)
    rec = synthetic(tmp_path, n=1500, seed=5, noise=0.03)
    run = cli("verify", rec.path, "--port", "sim", "--model", "full", "--json",
              env=cli_env(board))
    assert run.code == 0, run.out + run.err
    d = run.json()
    assert d["status"] == "ok" and d["als"] is FIT_ALS[board]
    plain = reference.fit(rec.mag.astype(float), "full")
    moved = _relative_a_inv(np.array(d["board"]["A_inv"]), plain.a_inv)
    if FIT_ALS[board]:
        assert moved > 10 * AGREEMENT  # the correction is on
    else:
        assert moved <= AGREEMENT


@each_firmware
def test_a_collection_at_50_hz_loses_no_sample(board, tmp_path):
    """The running estimate (a sphere fit every 32 samples) is the uncorrected one on both
    firmwares: with the noise bound in it (1.5 to 2 M cycles) the Mega lost 9 of 256."""
    rec = synthetic(tmp_path, n=600, seed=9, noise=0.03)
    with on_board(board, data=rec.path, loop=True) as sb:
        before = sb.sim.stats()["sensor"]["mag"]
        sb.board.check_command("cal start full")
        n = 0
        while n < 320:  # 10 running estimates; the final solve (which may drop a few) is not
            pump(sb.board, 1.0)
            n = int(sb.board.check_command("cal status").fields["n"])
        after = sb.sim.stats()["sensor"]["mag"]
        sb.board.check_command("cal stop")
    assert after["samples"] - before["samples"] >= 320
    assert after["overruns"] == before["overruns"]


@pytest.mark.parametrize("board", [b for b in FIT_ALS if FIT_ALS[b]] if BOARDS != (SKIPPED,)
                         else [SKIPPED])
def test_an_als_boards_own_calibration_is_the_als_fit_of_its_sums(board, tmp_path):
    """`cal start` from the sensor, `cal stop`: the result is ALS of the sums the board
    kept (its outlier gate decides which samples), and not the plain fit of them."""
    rec = synthetic(tmp_path, n=1200, seed=8, noise=0.03)
    with on_board(board, data=rec.path, loop=True) as sb:
        sb.board.check_command("cal start full 1000")
        done = event(sb.board, ("cal", "done"), 300)
        assert done.fields["status"] == "ok", done.text
        sums = board_sums(sb.board)
        got = sb.board.check_command("cal get")
    a_inv = np.array(got.line("A_inv").floats(9)).reshape(3, 3)
    b = np.array(got.line("b").floats(3))
    corrected = als.fit(sums, "full")
    assert corrected.noise_plausible and corrected.noise_var > 0
    ref = corrected.result
    assert np.linalg.norm(b - ref.b) <= AGREEMENT * ref.field
    assert _relative_a_inv(a_inv, ref.a_inv) <= AGREEMENT
    plain = als.fit(sums, "full", noise_var=0.0).result  # the same sums, uncorrected
    assert _relative_a_inv(a_inv, plain.a_inv) > 10 * AGREEMENT


def _relative_a_inv(a_inv: np.ndarray, ref: np.ndarray) -> float:
    """||A_inv - A_inv_ref||_F / ||A_inv_ref||_F, as verify judges it."""
    return float(np.linalg.norm(np.reshape(a_inv, (3, 3)) - ref) / np.linalg.norm(ref))


@pytest.mark.parametrize("board", ["uno-als"] if BOARDS != (SKIPPED,) else [SKIPPED])
def test_the_uno_als_image_has_no_motioncal_mode(board):
    with on_board(board) as sb:
        reply = sb.board.command("stream motioncal")
        assert not reply.ok and reply.code == "bad_args"
        assert sb.board.command("stream raw").ok  # the other streams as before


@each_firmware
def test_a_partial_sweep_at_low_noise_is_used_where_the_bias_is_removed(board, cli, tmp_path):
    """`ironfit calibrate` of the board tilted at most 30 degrees at 0.1 % noise (the suite's
    band+noise0.1%): the board's coverage is about a third. With the noise-bias correction
    the predicted error is small enough, and the fit is used; without it the plain fit's
    bias is not in the prediction, so the board refuses and says which way to turn."""
    rec = synthetic(tmp_path, n=900, seed=3, noise=0.001, coverage="band")
    run = cli("calibrate", "--port", f"sim:{rec.path}", "--samples", "600", "--json",
              env=cli_env(board))
    d = run.json()
    if FIT_ALS[board]:
        assert run.code == 0, run.out + run.err
        assert d["coverage"] < BOARD_COVERAGE_MIN
        assert 0.0 < d["error_deg"] < prediction.BOARD_ERROR_PARTIAL_DEG
        err = metrics.worst_direction_error_deg(np.array(d["A_inv"]), np.array(d["b"]),
                                                rec.data.truth.a, rec.data.truth.b)
        assert err < 1.0  # and the fit is good
    else:
        assert run.code == 1, run.out + run.err
        assert d["status"] == "invalid_cal" and "turn the board" in d["message"], d


@each_firmware
def test_a_partial_sweep_with_spikes_is_refused_everywhere(board, cli, tmp_path):
    """The same sweep with 2 % spikes: the gate keeps most out, but the few that land inside
    its band fall where a third of the sphere fixes the fit least, so with ALS too the
    board refuses partial coverage once its gate kept more than BOARD_PARTIAL_GATED_MAX
    samples out (docs/MODELS.md, "When the board refuses"), and says which way to turn."""
    rec = synthetic(tmp_path, n=900, seed=3, noise=0.001, coverage="band", outliers=0.02)
    assert "turn the board" in refused(cli, board, rec.path, 600)["message"]


@each_firmware
def test_a_partial_sweep_too_noisy_to_correct_is_refused_everywhere(board, cli, tmp_path):
    """The board tilted at most 30 degrees at 3 % noise, 4,500 samples: on a band the
    samples lie close to their mean, so ALS takes 3 % of the field for more than sensor
    noise and rejects its own estimate (`noise_rejected`). The fit is then the uncorrected
    one, a sphere 28 degrees off whose prediction (0.30 degrees) would pass the partial
    rule; like the firmware without ALS, every image refuses it and says which way to turn
    (docs/MODELS.md, "When the board refuses")."""
    rec = synthetic(tmp_path, n=4600, seed=1, noise=0.03, coverage="band",
                    axes=(1.5, 1.5**0.5, 1.0))
    assert "turn the board" in refused(cli, board, rec.path, 4500)["message"]


@each_firmware
def test_a_field_that_changes_as_the_board_turns_is_refused_everywhere(board, cli, tmp_path):
    """The whole sphere, but the field's strength swings by +-10 % as the board turns (a
    motor or a moving magnet nearby): the spread about the fit is more than sensor noise
    can make (ALS's own estimate, or without ALS the one auto's residual implies, is above
    5 % of the samples' RMS distance: `noise_rejected`), so no image uses the fit:
    `invalid_cal uncertain` though the predicted error (0.7 degrees) is below 3 (the fit
    would be 0.9 to 1.3 degrees off), with advice on the cause (docs/MODELS.md, "When the
    board refuses")."""
    clean = synthetic(tmp_path, n=1600, seed=12).data
    t = clean.truth
    gain = 1.0 + 0.1 * np.sin(2.0 * np.pi * np.arange(clean.mag.shape[0]) / 250.0)
    swinging = replace(clean, mag=np.rint(t.b + (clean.mag - t.b) * gain[:, None]).astype(np.int64))
    path = tmp_path / "swinging.csv"
    synth.write(swinging, path)
    assert "scatter more than sensor noise" in refused(cli, board, path, 1200)["message"]


@each_firmware
def test_a_fit_predicted_three_degrees_off_is_refused(board, cli, tmp_path):
    """The whole sphere, but 20 % noise on 150 samples fitted with `full`: every firmware
    refuses the fit (`invalid_cal uncertain`) and keeps the calibration it had. (`auto`
    takes the sphere there, whose 4 parameters the same samples fix to 1.5 degrees.)"""
    rec = synthetic(tmp_path, n=400, seed=4, noise=0.2)
    port = f"sim:{rec.path}"
    run = cli("calibrate", "--port", port, "--model", "full", "--samples", "150", "--json",
              env=cli_env(board))
    assert run.code == 1, run.out + run.err
    d = run.json()
    assert d["status"] == "invalid_cal", d
    assert "predicted error" in d["message"] and "collect more" in d["message"], d["message"]
    info = cli("info", "--port", port, "--json", env=cli_env(board)).json()
    assert info["cal_active"]["model"] == "identity"
