"""`ironfit verify` against the fake board: agreement, mismatches, refusals, the board untouched."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fakeboard import FakeBoard, fitted_cal

from ironfit import als, metrics, moments, synth
from ironfit.commands.verify import AGREEMENT, check_fits, check_sums
from ironfit.reference import fit


@pytest.fixture
def rec(tmp_path) -> Path:
    path = tmp_path / "r.csv"
    synth.write(synth.generate(synth.SynthOptions(n=400, seed=4)), path)
    return path


TOUCHING = ("cal load", "cal set", "cal clear", "cal save", "config")


def _touching(commands: list[str]) -> list[str]:
    """Commands that could change the board's calibration, EEPROM or settings."""
    return [c for c in commands if c.startswith(TOUCHING)]


def test_the_fake_agrees(cli, rec):
    with FakeBoard() as fake:
        run = cli("verify", rec, "--port", fake.port, "--json")
        active = fake.active
    assert run.code == 0, run.err
    d = run.json()
    assert d["status"] == "ok" and d["n"] == 400
    assert {c["name"] for c in d["checks"]} >= {"samples", "moment sums", "b (counts)"}
    assert all(c["ok"] is not False for c in d["checks"])
    assert d["board_sums"][0] == "400" and len(d["board_sums"]) == 35
    assert fake.commands.count("cal start auto 0 host") == 1
    assert sum(c.startswith("feed ") for c in fake.commands) == 400
    assert active is None and "calibration in use: unchanged" in run.err
    assert d["restored"].startswith("calibration in use: unchanged")
    assert _touching(fake.commands) == []  # nothing but the collection: no restoring


def test_a_board_that_removes_the_noise_bias_is_judged_against_the_als_reference(cli, tmp_path):
    # 3 % noise: ALS moves the fit by far more than the agreement limit, so judging
    # against the wrong reference would be a mismatch either way (`full` by name: auto
    # has a correction of its own, docs/MODELS.md, which comes close to ALS's)
    path = tmp_path / "noisy.csv"
    data = synth.generate(synth.SynthOptions(n=1500, seed=5, noise=0.03))
    synth.write(data, path)
    mag = data.mag
    plain, corrected = fit(mag.astype(float), "full"), als.board_reference(mag, "full")
    assert metrics.agreement(corrected, plain).a_inv > 10 * AGREEMENT
    for board_als in (True, False):
        with FakeBoard(board="mega", als=board_als, samples=mag) as fake:
            run = cli("verify", path, "--port", fake.port, "--model", "full", "--json")
        assert run.code == 0, run.err
        d = run.json()
        assert d["als"] is board_als and d["status"] == "ok"
        want = corrected if board_als else plain
        got = np.ravel(d["reference"]["A_inv"])
        assert got == pytest.approx(np.ravel(want.a_inv), rel=1e-9)
        assert ("ALS reference" in run.err) is board_als


def test_the_table(cli, rec):
    with FakeBoard() as fake:
        run = cli("verify", rec, "--port", fake.port, "--model", "axis")
    assert run.code == 0, run.err
    lines = run.out.splitlines()
    assert lines[0].split() == ["check", "board", "reference", "difference", "limit", "ok"]
    assert any(x.startswith("moment sums") and x.endswith("yes") for x in lines)
    assert lines[-1] == "ok: the board agrees with the reference"
    assert "cal start axis 0 host" in fake.commands and "feeding: 400/400" in run.err


def test_one_wrong_sum_is_a_mismatch(cli, rec):
    with FakeBoard(corrupt_sum=12) as fake:
        run = cli("verify", rec, "--port", fake.port)
    assert run.code == 1
    a, b, c = moments.EXPONENTS[12]
    assert any(
        x.startswith(f"  S[{a},{b},{c}] (#12)") and x.endswith("NO") for x in run.out.splitlines()
    )
    assert "MISMATCH" in run.out and "disagrees" in run.err


def test_a_file_that_needs_scale_is_refused_before_the_board(cli, tmp_path):
    (tmp_path / "f.csv").write_text("mx,my,mz\n1,2,3\n4.5,6,7\n")
    with FakeBoard() as fake:
        run = cli("verify", "f.csv", "--port", fake.port)
    assert run.code == 2 and "f.csv:3: found 4.5, 6, 7: verify feeds raw int16 counts" in run.err
    assert fake.commands == []
    (tmp_path / "big.csv").write_text("mx,my,mz\n1,2,40000\n")
    assert "big.csv:2" in cli("verify", "big.csv", "--port", "/dev/null").err


def test_a_saved_calibration_stays(cli, rec):
    cal = fitted_cal(seq=5)
    with FakeBoard(stored=cal) as fake:
        run = cli("verify", rec, "--port", fake.port)
        active, saved, stored = fake.active, fake.active_saved, fake.stored
        touching = _touching(fake.commands)
    assert run.code == 0, run.err
    assert "calibration in use: unchanged" in run.err and touching == []
    assert active == cal and saved and stored == cal


def test_an_unsaved_calibration_stays_exactly(cli, rec):
    cal = fitted_cal(seq=0)
    with FakeBoard(active=cal) as fake:
        run = cli("verify", rec, "--port", fake.port)
        active, saved, stored = fake.active, fake.active_saved, fake.stored
        touching = _touching(fake.commands)
    assert run.code == 0, run.err
    assert stored is None and not saved and touching == []
    assert active == cal  # every field, source and n included


def test_autosave_stays_on_and_the_eeprom_untouched(cli, rec):
    cal = fitted_cal(seq=2)
    with FakeBoard(stored=cal) as fake:
        fake.settings["autosave"] = 1
        run = cli("verify", rec, "--port", fake.port)
        autosave, stored = fake.settings["autosave"], fake.stored
        touching = _touching(fake.commands)
    assert run.code == 0, run.err
    assert touching == [] and autosave == 1 and stored == cal  # EEPROM untouched


def test_no_calibration_in_use_while_one_is_stored_stays_so(cli, rec):
    cal = fitted_cal(seq=2)
    with FakeBoard(stored=cal) as fake:
        fake.active = None  # identity in use while one is stored
        run = cli("verify", rec, "--port", fake.port)
        active, stored = fake.active, fake.stored
    assert run.code == 0, run.err
    assert active is None and stored == cal


def test_a_board_that_replaces_its_calibration_is_named(cli, rec):
    cal = fitted_cal(seq=2)
    with FakeBoard(stored=cal, host_replaces=True) as fake:
        run = cli("verify", rec, "--port", fake.port, "--json")
    assert run.code == 0, run.err  # the comparison itself is fine
    assert "CHANGED by the collection" in run.err and "cal load" in run.json()["restored"]


def test_verify_the_seed_recording(cli, seed_path):
    with FakeBoard() as fake:
        run = cli("verify", seed_path, "--port", fake.port, "--columns", "6,7,8", "--json")
    assert run.code == 0, run.err
    assert run.json()["n"] == 3000


# ---- the comparison ----------------------------------------------------------------------


def test_check_sums_names_each_differing_sum():
    host = moments.moment_sums(np.array([[1, 2, 3], [4, 5, 6]]))
    board = moments.MomentSums(2, tuple(v + (i in (3, 34)) for i, v in enumerate(host.sums)))
    rows = check_sums(board, host)
    assert [r.ok for r in rows] == [True, False, False, False]
    assert rows[2].name.startswith("  S[") and rows[2].difference == "1"


def test_check_fits_tolerances():
    m = synth.generate(synth.SynthOptions(n=500, seed=2)).mag.astype(float)
    ref = fit(m, "full")
    assert all(c.ok is not False for c in check_fits(ref, ref))
    off_b = replace(ref, b=ref.b + np.array([2e-4 * ref.field, 0, 0]))
    assert [c.ok for c in check_fits(off_b, ref) if c.name.startswith("b")] == [False]
    off_a = replace(ref, a_inv=ref.a_inv * (1 + 2e-4))
    assert [c.ok for c in check_fits(off_a, ref) if c.name.startswith("A_inv")] == [False]
    within = replace(ref, b=ref.b + 0.5e-4 * ref.field / np.sqrt(3))
    assert all(c.ok is not False for c in check_fits(within, ref))
    other = replace(ref, model="axis")
    assert [c.ok for c in check_fits(other, ref)][:2] == [True, False]
