"""`ironfit info` against the fake board, and every way of not reaching a board."""

from __future__ import annotations

import pytest
from fakeboard import FakeBoard, fitted_cal

from ironfit import ports
from ironfit.ports import open_serial


def test_info_text_of_an_uncalibrated_board(cli):
    with FakeBoard() as fake:
        run = cli("info", "--port", fake.port)
    assert run.code == 0, run.err
    assert f"uno on {fake.port}: ironfit 0.1.0, protocol 1" in run.out
    assert "magnetometer  +-2 gauss, 50 Hz, 0.080 mgauss per count" in run.out
    assert "in use        none (identity" in run.out and "stored        none" in run.out
    assert run.err == ""


def test_info_json_of_a_calibrated_board(cli):
    cal = fitted_cal(seq=7)
    with FakeBoard(stored=cal) as fake:
        run = cli("info", "--port", fake.port, "--json")
    assert run.code == 0, run.err
    d = run.json()
    assert d["status"] == "ok" and d["firmware"] == "0.1.0" and d["protocol"] == 1
    assert d["sensor"] == {"status": "ok", "addr": "0x1d", "id": "0x49"}
    assert d["mag"] == {"fs_gauss": 2, "odr_hz": 50.0, "mgauss_per_count": 0.08}
    assert d["settings"]["autosave"] == 0 and d["settings"]["progress"] == 1
    active, stored = d["cal_active"], d["cal_stored"]
    assert active["model"] == "full" and active["saved"] is True and active["seq"] == 7
    assert active["b"] == pytest.approx(cal.b, rel=1e-8)
    assert active["A_inv"][0] == pytest.approx(cal.a_inv[:3], rel=1e-8)
    assert stored["field"] == pytest.approx(cal.field) and stored["source"] == "board"


@pytest.mark.parametrize(("als", "word", "text"), [
    (True, True, "noise-bias correction (ALS) on"),
    (False, False, "plain (no ALS)"),
    (None, False, "plain (no ALS)"),  # older firmware: no `* fit` line, no correction
])
def test_info_says_whether_the_fits_remove_the_noise_bias(cli, als, word, text):
    with FakeBoard(board="mega", als=als) as fake:
        as_json = cli("info", "--port", fake.port, "--json")
        as_text = cli("info", "--port", fake.port)
    assert as_json.code == 0 and as_text.code == 0, as_json.err + as_text.err
    assert as_json.json()["als"] is word
    assert f"fit           {text}" in as_text.out


def test_info_text_shows_the_calibration(cli):
    with FakeBoard(stored=fitted_cal(seq=3)) as fake:
        run = cli("info", "--port", fake.port)
    assert "in use        full, field" in run.out and "saved, seq 3" in run.out
    assert "A_inv = [[" in run.out and "stored        full" in run.out


def test_info_through_noise_interleaved_lines_and_a_reset_on_open(cli):
    with FakeBoard(chatter=True, garbage=True, boot_delay_s=0.8) as fake:
        run = cli("info", "--port", fake.port, "--json")
    assert run.code == 0, run.err
    assert run.json()["board"] == "uno"


def test_trace_shows_the_exchange_on_stderr(cli):
    with FakeBoard() as fake:
        run = cli("info", "--port", fake.port, "--trace")
    assert run.code == 0
    assert "] > ping" in run.err and "] < ok pong" in run.err and "] > cal get" in run.err
    assert "> ping" not in run.out


def test_a_missing_port(cli):
    run = cli("info", "--port", "/dev/ttyNOSUCH")
    assert run.code == 2
    assert run.err.startswith("ironfit: error: /dev/ttyNOSUCH: no such port")
    assert "Traceback" not in run.err


def test_a_busy_port(cli):
    with FakeBoard() as fake, open_serial(fake.port):
        run = cli("info", "--port", fake.port, "--json")
    assert run.code == 2 and "port busy" in run.err
    assert run.json()["status"] == "port_error"


def test_no_answer(cli):
    with FakeBoard(firmware="silent") as fake:
        run = cli("info", "--port", fake.port)
    assert run.code == 2
    assert f"no answer from {fake.port} after 3.0 s: is the ironfit firmware flashed?" in run.err


def test_wrong_firmware(cli):
    with FakeBoard(firmware="other-shell") as fake:
        run = cli("info", "--port", fake.port)
    assert run.code == 2 and "not `info` as the ironfit firmware does" in run.err


def test_protocol_mismatch(cli):
    with FakeBoard(proto=2) as fake:
        run = cli("info", "--port", fake.port, "--json")
    assert run.code == 2 and "protocol 2; these host tools speak protocol 1" in run.err
    assert run.json()["status"] == "wrong_firmware"


def test_without_port_and_without_a_board(cli):
    if ports.candidates():
        pytest.skip("a board (or USB-serial adapter) is connected here")
    run = cli("info")
    assert run.code == 2 and "no board found" in run.err and "--port" in run.err
