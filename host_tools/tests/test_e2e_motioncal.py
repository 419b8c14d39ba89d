"""End to end: MotionCal against the simulated board, as a MotionCal user does it.

The user types `stream motioncal` once; from then on the board streams `Raw:`
lines, also after the reset that opening the port causes on an Uno. The
MotionCal side is `motioncal.MotionCalPeer` (written from MotionCal's sources,
docs/MOTIONCAL.md): it reads the Raw lines, sends the 68-byte packet of a
calibration, and waits for the Cal1/Cal2 echo that MotionCal's own check
accepts. The board then uses and stores the calibration; the protocol
client reads it back, and the EEPROM keeps it across resets.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_e2e_support import cal_get, each_board, event, sim_board, synthetic

from ironfit import motioncal, reference
from ironfit.commands.info import active_cal
from ironfit.device import Board

FS = 2  # gauss: the board's default full scale
RAW_LINES = 200


def rounded(x: np.ndarray) -> np.ndarray:
    """Nearest integer, ties away from zero (the firmware's rounding), within int16."""
    return np.clip(np.sign(x) * np.floor(np.abs(x) + 0.5), -32768, 32767).astype(int)


def expected_rows(values: np.ndarray, scale: float) -> set[tuple[int, ...]]:
    return {tuple(int(v) for v in row) for row in rounded(values * scale)}


def peer_of(board: Board, mid_stream: bool = False) -> motioncal.MotionCalPeer:
    return motioncal.MotionCalPeer(board.port, mid_stream)  # type: ignore[arg-type]


@each_board
def test_motioncal_streams_raw_lines_receives_stores_and_echoes_a_calibration(board, tmp_path):
    rec = synthetic(tmp_path, n=1200, seed=41)
    eeprom = tmp_path / "board.eeprom"
    with sim_board(board, data=rec.path, loop=True, eeprom=eeprom) as sb:
        reply = sb.board.check_command("stream motioncal 50")
        assert reply.final.text == "ok streaming kind=motioncal rate=50"
        peer = peer_of(sb.board)
        samples = peer.read_raw(RAW_LINES, timeout=60)
        assert peer.lf_only_lines == 0
        # every line is a sample of the recording in MotionCal's units: mgauss, 8192 per g
        mags = expected_rows(rec.mag.astype(float), motioncal.FS_MGAUSS_PER_COUNT[FS])
        accels = expected_rows(rec.data.accel.astype(float), 8192 / 16384)
        assert all(s.mag in mags for s in samples)
        assert all(s.accel in accels for s in samples)
        assert all(s.gyro == (0, 0, 0) for s in samples)
        assert len({s.mag for s in samples}) > RAW_LINES // 2  # a moving board, not one row

        # MotionCal's fit, here the reference fit of what MotionCal received
        counts = motioncal.mag_counts_of(samples, fs=FS)
        fit = reference.fit(counts, "full")
        cal = motioncal.to_motioncal(fit.a_inv, fit.b, fit.field, fs=FS)
        peer.send(cal)
        echo = peer.wait_echo(cal, timeout=20)
        assert echo.matches(cal)

        # the board uses and stores it, in its own convention
        sb.board.check_command("stop")
        held = active_cal(sb.board)
        a_inv, b, fields = held.a_inv, held.b, held.fields
        want_a, want_b, want_field = motioncal.from_motioncal(cal.as_float32(), fs=FS)
        assert fields.source == "motioncal" and fields.saved
        assert fields.model == "full" and fields.fs == FS
        np.testing.assert_allclose(a_inv, want_a, rtol=0, atol=2e-6 * np.abs(want_a).max())
        np.testing.assert_allclose(b, want_b, rtol=0, atol=1e-5 * want_field)
        assert fields.field == pytest.approx(want_field, rel=1e-6)
        # calibrated with it, the recording lies on the unit sphere (the fit's quality)
        h = (rec.mag - b) @ a_inv.T
        assert np.abs(np.linalg.norm(h, axis=1) - 1).max() < 0.05
        saved = cal_get(sb.board)
        sb.sim.reset()
        assert cal_get(sb.after_restart()) == saved


@each_board
def test_the_mode_survives_the_reset_that_opening_the_port_causes(board, tmp_path):
    rec = synthetic(tmp_path, n=600, seed=43)
    eeprom = tmp_path / "board.eeprom"
    with sim_board(board, data=rec.path, loop=True, eeprom=eeprom) as sb:
        sb.board.check_command("stream motioncal 25")
        sb.sim.reset()  # MotionCal opens the port: DTR resets an Uno
        peer = peer_of(sb.board, mid_stream=True)  # the reset may have cut a Raw: line
        assert len(peer.read_raw(20, timeout=30)) == 20  # no command sent since the reset
        # the ironfit tools still talk to it while it streams, and `stop` ends the mode
        client = sb.after_restart()
        assert client.check_command("ping").final.text == "ok pong"
        client.check_command("stop")
        sb.sim.reset()
        quiet = peer_of(sb.after_restart())
        with pytest.raises(motioncal.MotionCalError):
            quiet.read_raw(1, timeout=2)


@each_board
def test_broken_packets_and_bad_calibrations_change_nothing(board, tmp_path):
    rec = synthetic(tmp_path, n=600, seed=47)
    with sim_board(board, data=rec.path, loop=True) as sb:
        sb.board.check_command("cal start full 400")
        event(sb.board, ("cal", "done"), seconds=120)
        before = cal_get(sb.board)
        sb.board.check_command("stream motioncal 10")
        fit = reference.fit(rec.mag.astype(float), "full")
        good = motioncal.to_motioncal(fit.a_inv, fit.b, fit.field, fs=FS)
        packet = bytearray(motioncal.build_packet(good))
        packet[40] ^= 0x10  # one bit: the CRC fails
        weak = motioncal.MotionCalCalibration(
            mag_offsets_ut=good.mag_offsets_ut, field_ut=4.0, soft_iron=good.soft_iron
        )  # 4 uT: no Earth field is that weak
        peer = peer_of(sb.board)
        # a false start (the magic, then junk), the broken packet, then a refused one
        peer.port.write(motioncal.MAGIC + bytes(range(20)) + bytes(packet))
        peer.send(weak)
        with pytest.raises(motioncal.MotionCalError):
            peer.wait_echo(good, timeout=3)
        assert peer.last_other.startswith("! motioncal invalid_cal field")
        sb.board.check_command("stop")
        assert cal_get(sb.board) == before
        # and a good packet after all that is taken
        sb.board.check_command("stream motioncal 10")
        # a new peer, as a MotionCal opened now would be: the protocol client read the
        # port meanwhile, and the old peer's buffer may hold half a Raw: line
        peer = peer_of(sb.board)
        peer.send(good)
        assert peer.wait_echo(good, timeout=20).matches(good)
        sb.board.check_command("stop")
        fields = active_cal(sb.board).fields
        assert fields.source == "motioncal" and fields.saved
