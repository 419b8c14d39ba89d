"""ironfit.motioncal: packets, lines, conventions, and MotionCal played against a fake board."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from ironfit import motioncal, reference, synth
from ironfit.motioncal import (
    MAGIC,
    PACKET_BYTES,
    CalEcho,
    MotionCalCalibration,
    MotionCalError,
    MotionCalPeer,
    PacketReceiver,
    RawSample,
)

FS = 2  # gauss; 0.080 mgauss per count


def sample_cal() -> MotionCalCalibration:
    soft = np.array([[1.02, 0.015, -0.02], [0.015, 0.97, 0.01], [-0.02, 0.01, 1.01]])
    return MotionCalCalibration(np.array([12.5, -7.25, 30.0]), 48.5, soft)


# ---- the CRC and the packet ----------------------------------------------------------------


def test_crc_is_crc16_modbus():
    # The catalogued check value of CRC-16/MODBUS (poly 0x8005 reflected, init 0xFFFF).
    assert motioncal.crc16(b"123456789") == 0x4B37
    assert motioncal.crc16(b"") == 0xFFFF


def test_identity_packet_bytes_from_the_format():
    cal = MotionCalCalibration(np.zeros(3), 50.0, np.eye(3))
    packet = motioncal.build_packet(cal)
    assert len(packet) == PACKET_BYTES == 68
    assert packet[:2] == bytes([117, 84])
    one, fifty = bytes.fromhex("0000803f"), bytes.fromhex("00004842")  # float32 LE
    zero = bytes(4)
    body = zero * 9 + fifty + one * 3 + zero * 3
    assert packet[2:66] == body
    # The CRC goes low byte first, so the CRC over the whole packet is 0 (MODBUS residue).
    assert motioncal.crc16(packet) == 0
    assert packet[66:] == struct.pack("<H", motioncal.crc16(MAGIC + body))
    assert packet[66:] == bytes.fromhex("6aa4")  # as docs/MOTIONCAL.md shows it


def test_packet_order_of_the_floats():
    cal = sample_cal()
    values = struct.unpack("<16f", motioncal.build_packet(cal)[2:66])
    w = cal.soft_iron
    expected = [0, 0, 0, 0, 0, 0, 12.5, -7.25, 30.0, 48.5]
    expected += [w[0, 0], w[1, 1], w[2, 2], w[0, 1], w[0, 2], w[1, 2]]
    assert np.allclose(values, np.float32(expected))


def test_packet_round_trip():
    cal = sample_cal()
    back = motioncal.parse_packet(motioncal.build_packet(cal))
    assert np.allclose(back.mag_offsets_ut, cal.mag_offsets_ut)
    assert back.field_ut == pytest.approx(cal.field_ut)
    assert np.allclose(back.soft_iron, cal.soft_iron, atol=1e-7)
    assert np.array_equal(back.soft_iron, back.soft_iron.T)


def test_short_long_bad_magic_and_bad_crc_are_refused():
    packet = motioncal.build_packet(sample_cal())
    with pytest.raises(MotionCalError, match="68 bytes, got 67"):
        motioncal.parse_packet(packet[:-1])
    with pytest.raises(MotionCalError, match="68 bytes, got 69"):
        motioncal.parse_packet(packet + b"\0")
    with pytest.raises(MotionCalError, match="117 84, got 118 84"):
        motioncal.parse_packet(bytes([118]) + packet[1:])
    for i in range(2, PACKET_BYTES):  # any single flipped bit is caught
        broken = bytearray(packet)
        broken[i] ^= 0x10
        with pytest.raises(MotionCalError, match="CRC mismatch"):
            motioncal.parse_packet(bytes(broken))


def test_a_good_crc_around_nan_is_still_refused():
    body = MAGIC + struct.pack("<16f", *([float("nan")] + [0.0] * 15))
    packet = body + struct.pack("<H", motioncal.crc16(body))
    with pytest.raises(MotionCalError, match="NaN"):
        motioncal.parse_packet(packet)


def test_receiver_finds_packets_in_noise_and_resynchronises():
    cal = sample_cal()
    packet = motioncal.build_packet(cal)
    broken = bytearray(packet)
    broken[30] ^= 0xFF
    stream = b"Raw:1,2,3\r\n\x75" + bytes(broken[:40]) + packet + b"\x75\x54junk" + packet
    receiver = PacketReceiver()
    found = []
    for i in range(0, len(stream), 7):  # in pieces, as a serial port delivers them
        found += receiver.feed(stream[i : i + 7])
    assert len(found) == 2 and receiver.rejected >= 1
    assert np.allclose(found[0].soft_iron, cal.soft_iron, atol=1e-7)


# ---- the lines -------------------------------------------------------------------------------


def test_raw_line_format_and_parse():
    sample = RawSample((100, -200, 8192), (0, 0, 0), (-250, 31, 470))
    line = motioncal.format_raw_line(sample)
    assert line == "Raw:100,-200,8192,0,0,0,-250,31,470\r\n"
    assert motioncal.parse_line(line.rstrip("\r\n")) == sample


@pytest.mark.parametrize(
    "text, why",
    [
        ("Raw:1,2,3,4,5,6,7,8", "9 values expected, got 8"),
        ("Raw:1,2,3,4,5,6,7,8,9,10", "9 values expected, got 10"),
        ("Raw:1,2,3,4,5,6,7,8, 9", "not a number MotionCal reads"),
        ("Raw:1,2,3,4,5,6,7,8,1.5", "not a number MotionCal reads"),
        ("Raw:1,2,3,4,5,6,7,8,32768", "outside int16"),
        ("Cal1:1.0,2.0", "10 values expected"),
        ("Cal2:1,0,0,0,1,0,0,0,1", "not a number MotionCal reads"),  # no point: misread
    ],
)
def test_malformed_lines_are_explained(text, why):
    with pytest.raises(MotionCalError, match=why):
        motioncal.parse_line(text)


def test_other_lines_are_not_motioncal_lines():
    assert motioncal.parse_line("ok pong") is None
    assert motioncal.parse_line("Uni:1.0,2.0") is None


def test_echo_lines_and_motioncal_tolerance():
    cal = sample_cal()
    lines = motioncal.format_echo(cal).split("\r\n")
    cal1, cal2 = (motioncal.parse_line(t) for t in lines[:2])
    assert isinstance(cal1, CalEcho) and cal1.kind == "Cal1" and len(cal1.values) == 10
    assert isinstance(cal2, CalEcho) and cal2.kind == "Cal2" and len(cal2.values) == 9
    assert motioncal.echo_ok(cal1.values, cal.cal1())
    assert motioncal.echo_ok(cal2.values, cal.cal2())
    # MotionCal's test: within 0.0001 + 0.00003 |sent|.
    assert motioncal.echo_ok([48.5 + 0.0015], [48.5])
    assert not motioncal.echo_ok([48.5 + 0.0017], [48.5])
    assert not motioncal.echo_ok([1.0, 2.0], [1.0])


def test_three_decimals_are_not_enough_for_small_offsets():
    # PJRC's sketches print Cal1 with 3 decimals: 0.0005 off fails below about 13 uT.
    assert not motioncal.echo_ok([round(3.9005, 3)], [3.9005])
    assert motioncal.echo_ok([round(3.9005, 4)], [3.9005])
    assert motioncal.ECHO_DECIMALS == 4


# ---- the conventions ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fitted():
    data = synth.generate(synth.SynthOptions(n=1500, seed=11))
    raw = data.mag.astype(float)
    return raw, data.accel.astype(float), reference.fit(raw, "full")


def test_motioncal_calibrates_the_same_vectors_in_microtesla(fitted):
    raw, _, r = fitted
    cal = motioncal.to_motioncal(r.a_inv, r.b, r.field, FS)
    ut = 0.008  # uT per count at +-2 gauss
    assert np.allclose(cal.mag_offsets_ut, r.b * ut)
    assert cal.field_ut == pytest.approx(r.field * ut)
    assert np.linalg.det(cal.soft_iron) == pytest.approx(1.0, rel=1e-9)
    # MotionCal applies W (0.1 raw - V) to Raw: values in 0.1 uT: the same vector, in uT.
    raw_units = raw * 0.080  # counts -> mgauss = 0.1 uT
    assert np.allclose(cal.apply(raw_units), cal.field_ut * r.calibrate(raw), atol=1e-9)


def test_conversion_round_trip_at_every_full_scale(fitted):
    _, _, r = fitted
    for fs in (2, 4, 8, 12):
        a_inv, b, field = motioncal.from_motioncal(
            motioncal.to_motioncal(r.a_inv, r.b, r.field, fs), fs
        )
        assert np.allclose(a_inv, r.a_inv, rtol=1e-12) and np.allclose(b, r.b)
        assert field == pytest.approx(r.field)


def test_through_the_packet_the_calibration_survives_float32(fitted):
    raw, _, r = fitted
    cal = motioncal.parse_packet(
        motioncal.build_packet(motioncal.to_motioncal(r.a_inv, r.b, r.field, FS))
    )
    a_inv, b, field = motioncal.from_motioncal(cal, FS)
    h = (raw - b) @ a_inv.T
    assert np.max(np.abs(h - r.calibrate(raw))) < 1e-5
    assert field == pytest.approx(r.field, rel=1e-6)


def test_from_motioncal_refuses_nonsense():
    with pytest.raises(MotionCalError, match="field must be positive"):
        motioncal.from_motioncal(MotionCalCalibration(np.zeros(3), 0.0, np.eye(3)), FS)
    skew = np.eye(3)
    skew[0, 1] = 0.5
    with pytest.raises(MotionCalError, match="not symmetric"):
        motioncal.from_motioncal(MotionCalCalibration(np.zeros(3), 50.0, skew), FS)
    with pytest.raises(ValueError, match="full scale"):
        motioncal.ut_per_count(3)


def test_raw_samples_from_counts(fitted):
    raw, accel, _ = fitted
    samples = [motioncal.raw_sample(m, a, FS, 16384) for m, a in zip(raw[:50], accel[:50])]
    assert samples[0].mag == tuple(int(v) for v in np.rint(raw[0] * 0.080))
    assert samples[0].accel == tuple(int(v) for v in np.rint(accel[0] / 2))  # 16384 -> 8192 per g
    assert samples[0].gyro == (0, 0, 0)
    back = motioncal.mag_counts_of(samples, FS)
    assert np.max(np.abs(back - raw[:50])) <= 0.5 / 0.080 + 1e-9  # one mgauss of rounding


# ---- MotionCal against a (fake) board -----------------------------------------------------------


class FakeMotionCalBoard:
    """A board in MotionCal mode behind a pyserial-like read/write: it sends Raw: lines and
    echoes each calibration it receives (as it holds it: float32)."""

    def __init__(self, samples, line_end="\r\n", echo_shift=0.0, chatter=False, waiting=b""):
        self.samples = list(samples)
        self.line_end = line_end
        self.echo_shift = echo_shift
        self.chatter = chatter
        self.out = bytearray(waiting)  # bytes sent before the peer opened the port
        self.receiver = PacketReceiver()
        self.received = []
        self.sent = 0

    def read(self, size=1):
        if not self.out and self.sent < len(self.samples):
            line = motioncal.format_raw_line(self.samples[self.sent]).rstrip("\r\n")
            if self.chatter and self.sent % 5 == 0:
                self.out += ("# debug line" + self.line_end).encode()
            self.out += (line + self.line_end).encode()
            self.sent += 1
        data, self.out = bytes(self.out[:size]), self.out[size:]
        return data

    def reset_input_buffer(self):
        self.out.clear()

    def write(self, data):
        for cal in self.receiver.feed(data):
            self.received.append(cal)
            held = cal.as_float32()
            shifted = MotionCalCalibration(
                held.mag_offsets_ut + self.echo_shift, held.field_ut, held.soft_iron
            )
            self.out += motioncal.format_echo(shifted).replace("\r\n", self.line_end).encode()
        return len(data)


def raw_samples(fitted, count=40):
    raw, accel, _ = fitted
    return [motioncal.raw_sample(m, a, FS, 16384) for m, a in zip(raw[:count], accel[:count])]


def test_peer_reads_raw_lines_sends_a_packet_and_sees_the_echo(fitted):
    _, _, r = fitted
    board = FakeMotionCalBoard(raw_samples(fitted), chatter=True)
    peer = MotionCalPeer(board)
    samples = peer.read_raw(20, timeout=2.0)
    assert samples == board.samples[:20] and peer.other_lines >= 4
    cal = motioncal.to_motioncal(r.a_inv, r.b, r.field, FS)
    packet = peer.send(cal)
    assert len(packet) == 68 and len(board.received) == 1
    echo = peer.wait_echo(cal, timeout=2.0)
    assert echo.matches(cal) and len(echo.cal1) == 10 and len(echo.cal2) == 9


def test_peer_rejects_a_wrong_echo(fitted):
    _, _, r = fitted
    board = FakeMotionCalBoard(raw_samples(fitted), echo_shift=0.01)  # 0.01 uT off
    peer = MotionCalPeer(board)
    cal = motioncal.to_motioncal(r.a_inv, r.b, r.field, FS)
    peer.send(cal)
    with pytest.raises(MotionCalError, match="no Cal1:/Cal2: echo matching") as err:
        peer.wait_echo(cal, timeout=0.3)
    assert "last echo" in str(err.value)


def test_peer_explains_lines_without_cr(fitted):
    board = FakeMotionCalBoard(raw_samples(fitted), line_end="\n")
    peer = MotionCalPeer(board)
    with pytest.raises(MotionCalError, match="LF only: MotionCal needs CR"):
        peer.read_raw(5, timeout=0.3)


def test_a_peer_opened_mid_stream_skips_the_line_a_reset_cut(fitted):
    # what a reset leaves on the wire: a cut Raw: line, then the boot line with no CR between
    cut = b"Raw:7956! boot fw=ironfit/0.1.0 proto=1 board=uno sensor=ok cal=none"
    samples = raw_samples(fitted)
    with pytest.raises(MotionCalError, match="is not a number MotionCal reads"):
        MotionCalPeer(FakeMotionCalBoard(samples, waiting=cut)).read_raw(5, timeout=1.0)
    # opened after it (the bytes that waited are flushed), as MotionCal opens the port
    board = FakeMotionCalBoard(samples, waiting=b"Raw:1,2,3,4,5,6,7,8,9\r\n" + cut)
    peer = MotionCalPeer(board, mid_stream=True)
    board.out += cut  # a reset after the open: the first line may still be a cut one
    assert peer.read_raw(5, timeout=1.0) == samples[1:6]  # the first ended the cut line
