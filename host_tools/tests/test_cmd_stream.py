"""`ironfit stream` against the fake board: CSV rows, counts, rates, Ctrl-C, stalls."""

from __future__ import annotations

import threading

import pytest
from fakeboard import FakeBoard, fitted_cal, interrupt, start_cli

from ironfit import csvio
from ironfit.commands.stream import COLUMNS, parse_stream_line
from ironfit.device import parse_line


def test_raw_rows_to_stdout(cli):
    with FakeBoard(speed=5.0) as fake:
        run = cli("stream", "--port", fake.port, "--count", "5", "--rate", "50")
    assert run.code == 0, run.err
    lines = run.out.splitlines()
    assert lines[0] == "mx,my,mz,ax,ay,az,t_ms,saturated,overrun" and len(lines) == 6
    assert all(len(x.split(",")) == 9 for x in lines[1:])
    assert fake.commands[-2:] == ["stream raw 50", "stop"]
    assert "raw: 5 rows in" in run.err


def test_raw_stream_is_a_recording_the_fit_reads(cli, tmp_path):
    with FakeBoard(speed=20.0) as fake:
        run = cli("stream", "raw", "--port", fake.port, "--count", "200", "--rate", "50",
                  "--csv", "s.csv")  # fmt: skip
    assert run.code == 0 and run.out == ""
    samples = csvio.read_samples(tmp_path / "s.csv")
    assert samples.raw.shape == (200, 3)
    fit = cli("fit", "s.csv", "--json")
    assert fit.code == 0 and fit.json()["status"] == "ok"


@pytest.mark.parametrize("kind", ["cal", "unit", "heading"])
def test_calibrated_kinds(cli, kind):
    with FakeBoard(speed=5.0, stored=fitted_cal()) as fake:
        run = cli("stream", kind, "--port", fake.port, "--count", "3")
    assert run.code == 0, run.err
    lines = run.out.splitlines()
    assert lines[0] == ",".join(COLUMNS[kind]) and len(lines) == 4
    assert all(len(x.split(",")) == len(COLUMNS[kind]) for x in lines[1:])
    assert f"stream {kind} 10" in fake.commands


def test_calibrated_kind_without_a_calibration(cli):
    with FakeBoard() as fake:
        run = cli("stream", "unit", "--port", fake.port)
    assert run.code == 1 and "no_cal: no calibration in use" in run.err


@pytest.mark.parametrize("rate", ["0", "51"])
def test_rates_outside_the_data_rate(cli, rate):
    with FakeBoard() as fake:
        run = cli("stream", "--port", fake.port, "--rate", rate)
    assert run.code == 2 and "--rate: 1..50 Hz" in run.err
    assert not any(c.startswith("stream") for c in fake.commands)


def test_ctrl_c_stops_the_board(tmp_path):
    with FakeBoard(speed=2.0) as fake:
        proc = start_cli("stream", "--port", fake.port, "--rate", "50", cwd=tmp_path)
        code, out, err = interrupt(proc, lambda: "stream raw 50" in fake.commands)
        assert fake.stream is None
    assert code == 0, err
    assert fake.commands[-1] == "stop" and "stopped by Ctrl-C" in err
    assert all(len(x.split(",")) == 9 for x in out.splitlines())  # whole rows only


def test_ctrl_c_while_the_board_answers_the_start_stops_it_too(tmp_path):
    # the board streams but its `ok streaming` comes late: Ctrl-C lands while the CLI waits
    with FakeBoard(speed=2.0, late_reply_s={"stream": 1.0}) as fake:
        proc = start_cli("stream", "--port", fake.port, "--rate", "50", cwd=tmp_path)
        code, _out, err = interrupt(proc, lambda: "stream raw 50" in fake.commands)
        assert fake.stream is None
    assert code == 0, err
    assert fake.commands[-1] == "stop" and "stopped by Ctrl-C" in err


def test_a_board_that_stops_sending(cli):
    with FakeBoard(speed=2.0) as fake:
        threading.Timer(1.0, lambda: setattr(fake, "sensor_ok", False)).start()
        run = cli("stream", "--port", fake.port)
    assert run.code == 1 and "no stream line for 3 s" in run.err
    assert fake.commands[-1] == "stop"


@pytest.mark.parametrize(
    ("text", "values"),
    [
        ("s raw 10 1 2 3 4 5 6 -", ("1", "2", "3", "4", "5", "6", "10", "0", "0")),
        ("s raw 10 1 2 3 4 5 6 SO", ("1", "2", "3", "4", "5", "6", "10", "1", "1")),
        ("s raw 10 1 2 3 4 5 6 O", ("1", "2", "3", "4", "5", "6", "10", "0", "1")),
        ("s unit 5 0.1 0.2 0.3", ("5", "0.1", "0.2", "0.3")),
    ],
)
def test_stream_lines(text, values):
    kind = text.split()[1]
    row = parse_stream_line(parse_line(text), kind)  # type: ignore[arg-type]
    assert row is not None and row.values == values


@pytest.mark.parametrize(
    "text",
    [
        "s raw 10 1 2 3 4 5 6",  # no flags
        "s raw 10 1 2 3 4 5 6 X",
        "s raw 10 1 2 x 4 5 6 -",
        "s unit 5 0.1 0.2",
        "s unit 5 0.1 0.2 0.3 0.4",
        "s cal 1 nan 2 3 4",
        "s heading 1 2 3 4",  # another kind
    ],
)
def test_malformed_stream_lines(text):
    kind = text.split()[1]
    wanted = "unit" if kind == "heading" else kind  # a line of another kind is not a row
    assert parse_stream_line(parse_line(text), wanted) is None  # type: ignore[arg-type]
