"""End to end: a full calibration on the simulated board recovers the truth, and agrees with
the NumPy reference on exactly the samples the board summed.

A synthetic distorted field (`ironfit synth`: whole sphere, 0.5 % noise) plays
in the virtual sensor, one row per magnetometer sample. Which rows the board
took is found from its exact moment sums (`cal sums`): the run of consecutive
rows with those 35 sums, or the streamed raw samples with them.
"""

from __future__ import annotations

import time

import numpy as np
from test_e2e_support import (
    IronfitSim,
    board_sums,
    each_board,
    fit_json,
    need,
    pump,
    sim_board,
    slots,
    synthetic,
)

from ironfit import core, csvio, metrics, moments, reference
from ironfit.commands.info import active_cal
from ironfit.commands.stream import parse_stream_line
from ironfit.device import Board, Line
from ironfit.ports import open_serial
from ironfit.simulator import rows_summed

MAX_WORST_DIRECTION_DEG = 0.5  # the calibration against the truth
CORE_TOLERANCE = 1e-4  # the core against the reference: |db| / field, ||dA||_F / ||A||_F
SAMPLES = 1000
STREAMED_SAMPLES = 600
STREAMED_RATE_HZ = 25


def check_against_reference_and_truth(
    a_inv: np.ndarray, b: np.ndarray, model: str, samples: np.ndarray, truth: dict
) -> None:
    ref = reference.fit(samples.astype(float), "auto")
    assert ref.ok and ref.model == model
    assert np.linalg.norm(b - ref.b) <= CORE_TOLERANCE * ref.field
    assert np.linalg.norm(a_inv - ref.a_inv) <= CORE_TOLERANCE * np.linalg.norm(ref.a_inv)
    a_true, b_true = np.array(truth["A"]), np.array(truth["b"])
    for cal in ((a_inv, b), (ref.a_inv, ref.b)):
        assert metrics.worst_direction_error_deg(*cal, a_true, b_true) <= MAX_WORST_DIRECTION_DEG


@each_board
def test_calibration_through_the_host_tools(board, cli, tmp_path):
    made = cli("synth", "field.csv", "-n", "3000", "--seed", "21", "--noise", "0.005", "--json")
    assert made.code == 0, made.err
    truth = made.json()
    rows = csvio.read_samples(tmp_path / "field.csv").raw_int16()
    eeprom = tmp_path / "board.eeprom"
    sim = IronfitSim(
        *("--firmware", str(need(board)), "--data", "field.csv", "--loop"),
        *("--eeprom", str(eeprom)),
        cwd=tmp_path,
    )
    try:
        run = cli(
            *("calibrate", "--port", sim.port, "--samples", SAMPLES),
            *("--yes", "--output", "cal.json"),
        )
        assert run.code == 0, run.err
        result = fit_json(tmp_path / "cal.json")
        board = Board(open_serial(sim.port), sim.port)
        board.handshake()
        sums = board_sums(board)
        board.port.close()  # type: ignore[attr-defined]
    finally:
        assert sim.stop() == 0, sim.err
    assert result["status"] == "ok" and result["saved"] is True and result["n"] == SAMPLES
    assert sums.n == SAMPLES
    taken = rows_summed(rows, sums)
    assert taken is not None, "no run of the recording's rows has the board's exact sums"
    assert moments.moment_sums(taken) == sums
    a_inv, b = np.array(result["A_inv"]), np.array(result["b"])
    check_against_reference_and_truth(a_inv, b, result["model"], taken, truth)
    # What the EEPROM holds (read without the firmware) is what the board reported.
    stored = slots(eeprom.read_bytes())
    assert len(stored) == 1
    np.testing.assert_allclose(stored[0].floats[:9], a_inv.ravel(), rtol=1e-6)
    np.testing.assert_allclose(stored[0].floats[9:12], b, rtol=1e-6, atol=1e-3)


@each_board
def test_raw_samples_streamed_while_collecting_are_the_ones_summed(board, tmp_path):
    rec = synthetic(tmp_path, n=3000, seed=23)
    with sim_board(board, data=rec.path, loop=True) as sb:
        streamed = collect_with_raw_stream(sb.board, STREAMED_SAMPLES)
        sums = board_sums(sb.board)
        cal = active_cal(sb.board)
    # every sample streams; the warm-up's are not summed (docs/MODELS.md, "Outlier gate")
    assert sums.n >= STREAMED_SAMPLES - core.ENG_WARM_UP_N
    taken = rows_summed(streamed, sums, looped=False)
    assert taken is not None, "the streamed samples do not contain the ones the board summed"
    truth = rec.data.truth.to_json()
    check_against_reference_and_truth(cal.a_inv, cal.b, cal.fields.model, taken, truth)


@each_board
def test_the_boards_outlier_gate_is_the_engines_on_the_streamed_samples(board, tmp_path):
    """With spikes in the data, the board's sums are those of the host's run of the same
    engine (core.engine_collect, the gate included: the Mega's with its ellipsoid anchor,
    the ALS build's) over the samples it streamed."""
    rec = synthetic(tmp_path, n=3000, seed=27, outliers=0.02)
    with sim_board(board, data=rec.path, loop=True) as sb:
        streamed = collect_with_raw_stream(sb.board, STREAMED_SAMPLES)
        sums = board_sums(sb.board)
    mirrored = [
        run
        for start in range(len(streamed) - sums.n + 1)
        if (run := core.engine_collect(streamed[start:], "auto", target=sums.n,
                                       als=board == "mega")).sums == sums
    ]
    assert len(mirrored) == 1, "no start in the stream gives the board's exact sums"
    assert len(mirrored[0].gated) >= 5  # 2 % spikes in about 600 samples: most were gated


def collect_with_raw_stream(board: Board, samples: int) -> np.ndarray:
    """The raw stream at the data rate around a collection the host stops (`cal stop`) once
    `samples` came.

    The board drops an `s` line whole when its transmit buffer lacks room (64
    bytes on AVR), so nothing may crowd the lines: no progress lines, no solve
    at a target count (it runs before the last sample's line), and 25 Hz, not
    50: the engine's estimate every 32 samples delays that sample's line, and
    at 50 Hz the next line then finds the buffer still full.
    """
    rows: list[tuple[int, int, int]] = []

    def keep(line: Line) -> None:
        row = parse_stream_line(line, "raw")
        if row is not None:
            rows.append((int(row.values[0]), int(row.values[1]), int(row.values[2])))

    board.subscribe("s", keep)
    board.check_command("config progress 0")
    board.check_command(f"config mag_odr {STREAMED_RATE_HZ}")
    board.check_command(f"stream raw {STREAMED_RATE_HZ}")
    board.check_command("cal start auto 0")
    first = len(rows)
    deadline = time.monotonic() + 180
    while len(rows) - first < samples and time.monotonic() < deadline:
        board.next_async(0.05)  # files the `s` lines (to keep) as they come
    board.check_command("cal stop", timeout=10)
    pump(board, 0.3)
    board.check_command("stop")
    board.subscribe("s", None)
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


@each_board
def test_the_board_keeps_outlier_spikes_out_of_its_calibration(board, cli, tmp_path):
    # 1 % of the samples carry a spike of 1..3 x the field (docs/MODELS.md, "Outlier gate")
    made = cli(
        *("synth", "spiky.csv", "-n", "3000", "--seed", "25", "--outliers", "0.01"),
        "--json",
    )
    assert made.code == 0, made.err
    truth = made.json()
    a_true, b_true = np.array(truth["A"]), np.array(truth["b"])
    sim = IronfitSim(
        *("--firmware", str(need(board)), "--data", "spiky.csv", "--loop"), cwd=tmp_path
    )
    try:
        run = cli(
            *("calibrate", "--port", sim.port, "--samples", "1500"),
            *("--model", "full", "--yes", "--output", "cal.json"),
        )
        assert run.code == 0, run.err
    finally:
        assert sim.stop() == 0, sim.err
    result = fit_json(tmp_path / "cal.json")
    assert result["status"] == "ok" and result["n"] == 1500
    assert "spikes kept out" in run.err  # the progress lines say so while collecting
    on_board = metrics.worst_direction_error_deg(
        np.array(result["A_inv"]), np.array(result["b"]), a_true, b_true
    )
    # the same recording fitted on the host with every sample, spikes included
    host = cli("fit", "spiky.csv", "--model", "full", "--json")
    assert host.code == 0, host.err
    every_sample = metrics.worst_direction_error_deg(
        np.array(host.json()["A_inv"]), np.array(host.json()["b"]), a_true, b_true
    )
    assert on_board < 1.0
    assert every_sample > 4 * on_board
