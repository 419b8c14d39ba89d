"""Every board command end to end against the real device logic: the native host board.

build/native/ironfit-hostboard (`make hostboard`) runs lib/ironfit's device
code on a pty with a CSV-fed sensor (real time, 50 Hz) and an EEPROM file;
`ironfit` runs as a user runs it, with --port.
"""

from __future__ import annotations

import json
import re
import select
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from fakeboard import interrupt, start_cli

from ironfit import csvio, synth
from ironfit.ports import hostboard_path, open_board

BINARY = hostboard_path()
pytestmark = pytest.mark.skipif(
    not BINARY.is_file(), reason=f"{BINARY} not built: run `make hostboard`"
)


class HostBoard:
    """One ironfit-hostboard process on a pty, with its EEPROM file kept across restarts."""

    def __init__(self, tmp: Path, csv: Path | None) -> None:
        self.eeprom = tmp / "board.eeprom"
        self.csv = csv
        self.proc: subprocess.Popen[str] | None = None
        self.port = ""

    def start(self) -> HostBoard:
        args = [str(BINARY), "--pty", "--eeprom", str(self.eeprom)]
        if self.csv is not None:
            args += ["--csv", str(self.csv)]
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], 5)
        line = self.proc.stdout.readline() if ready else ""
        assert line.startswith("pty "), line
        self.port = line.split()[1]
        return self

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.communicate(timeout=5)
            self.proc = None

    def restart(self) -> None:
        self.stop()
        self.start()


@pytest.fixture
def sensor_csv(tmp_path: Path) -> Path:
    path = tmp_path / "sensor.csv"
    synth.write(synth.generate(synth.SynthOptions(n=1000, seed=11)), path)
    return path


@pytest.fixture
def board(tmp_path: Path, sensor_csv: Path):
    hb = HostBoard(tmp_path, sensor_csv).start()
    yield hb
    hb.stop()


def test_info(cli, board):
    run = cli("info", "--port", board.port)
    assert run.code == 0, run.err
    assert "protocol 1" in run.out and "sensor        ok (address 0x1d, id 0x49)" in run.out
    d = cli("info", "--port", board.port, "--json").json()
    assert d["cal_active"]["model"] == "identity" and d["cal_stored"] is None
    assert d["settings"] == {
        "mag_fs": 2,
        "mag_odr": 50,
        "accel_fs": 2,
        "autosave": 0,
        "progress": 1,
    }


def test_calibrate_save_and_the_eeprom_keeps_it(cli, board):
    run = cli("calibrate", "--port", board.port, "--samples", "150", "--save", "--json")
    assert run.code == 0, run.err
    d = run.json()
    assert d["status"] == "ok" and d["n"] == 150 and d["saved"] is True and d["seq"] is not None
    assert d["field"] == pytest.approx(6000.0, rel=0.02) and d["verdict"] in ("good", "fair")
    board.restart()  # power cycle: the EEPROM file stays
    info = cli("info", "--port", board.port, "--json").json()
    assert info["cal_active"]["saved"] is True and info["cal_active"]["seq"] == d["seq"]
    assert info["cal_stored"]["model"] == d["model"] and info["cal_stored"]["n"] == 150
    assert np.allclose(info["cal_active"]["A_inv"], d["A_inv"], rtol=1e-6)


def test_calibrate_until_ctrl_c(tmp_path, board):
    # 5 s at 50 Hz: enough samples for the board to see half of the directions (about 100
    # of the random ones; it refuses less, docs/MODELS.md "When the board refuses")
    proc = start_cli("calibrate", "--port", board.port, "--samples", "0", "--json", cwd=tmp_path)
    started = time.monotonic()
    code, out, err = interrupt(proc, lambda: time.monotonic() - started > 5.0)
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "ok" and d["n"] >= 150 and d["branch"] in ("lg", "frobenius")
    assert d["reason"] in ("bic", "coplanar") and set(d["model_residuals"]) == {
        "sphere",
        "axis",
        "full",
    }


def test_streams(cli, board, tmp_path):
    raw = cli("stream", "--port", board.port, "--count", "5", "--rate", "50")
    assert raw.code == 0, raw.err
    assert len(raw.out.splitlines()) == 6
    refused = cli("stream", "unit", "--port", board.port, "--count", "2")
    assert refused.code == 1 and "no_cal" in refused.err
    assert cli("calibrate", "--port", board.port, "--samples", "100").code == 0
    for kind, width in (("cal", 5), ("unit", 4), ("heading", 4)):
        run = cli("stream", kind, "--port", board.port, "--count", "3", "--rate", "25")
        assert run.code == 0, run.err
        rows = [r.split(",") for r in run.out.splitlines()[1:]]
        assert len(rows) == 3 and all(len(r) == width for r in rows)
        if kind == "unit":
            h = np.array(rows, dtype=float)[:, 1:]
            assert np.allclose(np.linalg.norm(h, axis=1), 1.0, atol=0.05)
        if kind == "cal":
            assert np.allclose(np.array(rows, dtype=float)[:, 4], 48.0, rtol=0.05)


def test_record_plays_back_the_sensor(cli, board, sensor_csv, tmp_path):
    run = cli("record", "--port", board.port, "rec.csv", "--samples", "60")
    assert run.code == 0, run.err
    got = csvio.read_table(tmp_path / "rec.csv").values.astype(int)
    assert got.shape == (60, 7) and got[0, 6] == 0
    source = csvio.read_table(sensor_csv).values[:, :6].astype(int)
    start = next(i for i in range(len(source)) if (source[i] == got[0, :6]).all())
    expected = np.take(source, np.arange(start, start + 60), axis=0, mode="wrap")
    assert (got[:, :6] == expected).all()  # every sample, in order, none lost
    # t_ms is the host board's wall clock: 20 ms apart at 50 Hz, give or take a busy machine
    steps = np.diff(got[:, 6])
    assert np.all(steps > 0) and np.median(steps) == 20


def test_upload_reads_back_exactly(cli, board, sensor_csv, tmp_path):
    fit = cli("fit", sensor_csv, "--json")
    assert fit.code == 0
    (tmp_path / "fit.json").write_text(fit.out)
    run = cli("upload", "fit.json", "--port", board.port, "--save", "--json")
    assert run.code == 0, run.err
    d = run.json()
    assert d["read_back_exact"] is True and d["saved"] is True
    info = cli("info", "--port", board.port, "--json").json()
    assert info["cal_stored"]["source"] == "host" and info["cal_active"]["model"] == d["model"]


def test_upload_rejected_by_validation(cli, board, sensor_csv, tmp_path):
    fit = json.loads(cli("fit", sensor_csv, "--json").out)
    fit["field"] = 1.0e6  # no Earth field is that strong at any full scale
    (tmp_path / "bad.json").write_text(json.dumps(fit))
    run = cli("upload", "bad.json", "--port", board.port)
    assert run.code == 1 and "invalid_cal" in run.err


def test_verify_the_seed_recording(cli, board, seed_path):
    run = cli("verify", seed_path, "--columns", "6,7,8", "--port", board.port, "--json")
    assert run.code == 0, run.err
    d = run.json()
    assert d["status"] == "ok" and d["n"] == 3000
    sums = next(c for c in d["checks"] if c["name"] == "moment sums")
    assert sums["ok"] is True and sums["difference"] == "0 differ"


def test_verify_leaves_an_unsaved_board_calibration_as_it_was(cli, board, sensor_csv):
    assert cli("calibrate", "--port", board.port, "--samples", "100").code == 0
    before = cli("info", "--port", board.port, "--json").json()
    run = cli("verify", sensor_csv, "--port", board.port, "--model", "sphere")
    assert run.code == 0, run.err
    assert "calibration in use: unchanged" in run.err
    after = cli("info", "--port", board.port, "--json").json()
    assert after["cal_active"] == before["cal_active"]  # source=board, n, res, cov included
    assert after["cal_stored"] is None and before["cal_active"]["saved"] is False


def test_verify_with_autosave_leaves_the_eeprom_alone(cli, board, sensor_csv):
    assert cli("calibrate", "--port", board.port, "--samples", "100", "--save").code == 0
    with open_board(board.port) as b:
        b.check_command("config autosave 1")
    before = cli("info", "--port", board.port, "--json").json()
    eeprom = board.eeprom.read_bytes()
    run = cli("verify", sensor_csv, "--port", board.port)
    assert run.code == 0, run.err
    assert "calibration in use: unchanged" in run.err
    after = cli("info", "--port", board.port, "--json").json()
    assert after["cal_stored"] == before["cal_stored"] and after["settings"]["autosave"] == 1
    assert after["cal_active"] == before["cal_active"]
    assert board.eeprom.read_bytes() == eeprom  # not a byte written


def test_no_sensor(cli, tmp_path):
    hb = HostBoard(tmp_path, None).start()
    try:
        run = cli("calibrate", "--port", hb.port, "--samples", "10")
        assert run.code == 1 and "sensor: the sensor is absent or failing" in run.err
        info = cli("info", "--port", hb.port, "--json").json()
        assert info["sensor"]["status"] == "no_device"
    finally:
        hb.stop()


def test_port_hostboard_runs_one_for_the_command(cli, sensor_csv, tmp_path):
    run = cli("record", "--port", f"hostboard:{sensor_csv}", "r.csv", "--samples", "20")
    assert run.code == 0, run.err
    got = csvio.read_table(tmp_path / "r.csv").values[:, :6]
    source = csvio.read_table(sensor_csv).values[:, :6]
    assert any((source[i] == got[0]).all() for i in range(len(source)))  # the file's samples
    info = cli("info", "--port", "hostboard", "--json")
    assert info.code == 0 and info.json()["sensor"]["status"] == "ok"
    missing = cli("info", "--port", "hostboard:nope.csv")
    assert missing.code == 2 and "nope.csv: no such recording" in missing.err


def test_motioncal_mode_on_survives_a_restart_and_off(cli, board):
    on = cli("motioncal", "--port", board.port, "--rate", "25", "--json")
    assert on.code == 0, on.err
    d = on.json()
    assert d["mode"] == "motioncal" and d["rate_hz"] == 25 and d["raw"]["gyro"] == [0, 0, 0]
    assert 0 < sum(abs(v) for v in d["raw"]["mag"]) and abs(d["raw"]["accel"][2]) > 0
    board.restart()  # as when MotionCal opens the port: the mode comes back by itself
    again = cli("motioncal", "--port", board.port)  # the tools still talk to it meanwhile
    assert again.code == 0, again.err
    assert "MotionCal mode on at 50 Hz" in again.out and "Send Cal" in again.out
    off = cli("motioncal", "--off", "--port", board.port, "--json")
    assert off.code == 0, off.err
    assert off.json()["mode"] == "off" and off.json()["cal_active"]["model"] == "identity"
    board.restart()
    raw = cli("stream", "--port", board.port, "--count", "2", "--rate", "50")
    assert raw.code == 0 and len(raw.out.splitlines()) == 3  # a board like any other again
    bad = cli("motioncal", "--port", board.port, "--rate", "500")
    assert bad.code == 2 and "--rate 500" in bad.err


def test_motioncal_without_a_sensor_says_so(cli, tmp_path):
    hb = HostBoard(tmp_path, None).start()
    try:
        run = cli("motioncal", "--port", hb.port)
        assert run.code == 1 and "sensor" in run.err
    finally:
        hb.stop()


def test_calibrate_refuses_too_little_coverage_and_says_which_way_to_turn(cli, tmp_path):
    band = tmp_path / "band.csv"  # tilts of +-30 degrees only: under half of the directions
    synth.write(synth.generate(synth.SynthOptions(n=1000, seed=5, coverage="band")), band)
    hb = HostBoard(tmp_path, band).start()
    try:
        run = cli("calibrate", "--port", hb.port, "--samples", "600", "--json")
        assert run.code == 1, run.err
        d = run.json()
        assert d["status"] == "invalid_cal" and d["saved"] is False
        assert "cover" in d["message"] and "it needs 50 %" in d["message"]
        assert re.search(r"field points along its [+-][xyz] axis", d["message"]), d["message"]
        info = cli("info", "--port", hb.port, "--json").json()
        assert info["cal_active"]["model"] == "identity" and info["cal_stored"] is None
    finally:
        hb.stop()


def test_calibrate_accepts_a_slow_sweep(cli, tmp_path):
    # The board turned in one slow pass, the field going from +z to -z in its axes (make
    # stack-report's spiral, fwstack's soft and hard iron): its running estimate lies off
    # while the lower half is unseen, but the bins are kept and the fit is used.
    golden = np.pi * (3.0 - np.sqrt(5.0))
    i = np.arange(400)
    z = 1.0 - 2.0 * (i + 0.5) / 400
    r = np.sqrt(1.0 - z * z)
    u = np.stack([r * np.cos(golden * i), r * np.sin(golden * i), z], axis=1)
    mag = np.round(np.array([350.0, -820.0, 140.0]) + u * np.array([5200.0, 6100.0, 4700.0]))
    sweep = tmp_path / "sweep.csv"
    sweep.write_text(
        "mx,my,mz,ax,ay,az\n" + "".join(f"{x:.0f},{y:.0f},{w:.0f},0,0,16384\n" for x, y, w in mag)
    )
    hb = HostBoard(tmp_path, sweep).start()
    try:
        run = cli("calibrate", "--port", hb.port, "--samples", "400", "--model", "full", "--json")
        assert run.code == 0, run.err
        d = run.json()
        assert d["status"] == "ok" and d["coverage"] >= 0.5, d
    finally:
        hb.stop()
