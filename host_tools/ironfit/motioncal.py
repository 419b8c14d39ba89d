"""MotionCal's side of the exchange (docs/MOTIONCAL.md), written from its documented format.

PJRC's MotionCal reads a board's serial output and sends back a calibration:

  board -> MotionCal  `Raw:AX,AY,AZ,GX,GY,GZ,MX,MY,MZ` + CR: nine int16 decimals;
                      accelerometer 8192 per g, gyroscope 16 per deg/s,
                      magnetometer 10 per uT (0.1 uT = 1 mgauss each)
  MotionCal -> board  68 bytes: 117, 84, sixteen little-endian float32
                      (accel offsets 3, gyro offsets 3, mag offsets 3 in uT, field in uT,
                      soft iron xx, yy, zz, xy, xz, yz), CRC-16 little-endian
  board -> MotionCal  `Cal1:` ten decimals (offsets, field) and `Cal2:` nine (soft iron,
                      row-major) + CR, the echo MotionCal compares with what it sent

The CRC is CRC-16/MODBUS: reflected polynomial 0xA001 (0x8005), initial value
0xFFFF, no final XOR, over the magic and the 64 data bytes, sent low byte
first; so the CRC over all 68 bytes of a good packet is 0.

MotionCal's calibration: h_uT = W (0.1 x raw - V), |h_uT| about B. Ours
(docs/MODELS.md): h = A_inv (m - b), |h| = 1, m in counts at a full scale.
With u = uT per count: V = u b, B = u field, W = field A_inv (determinant 1).

This module builds and checks packets, parses and formats the lines, converts
between the two conventions, and plays MotionCal against a board on a serial
port (MotionCalPeer), so a test can check a firmware's MotionCal mode.
"""

from __future__ import annotations

import math
import re
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .errors import IronfitError
from .exports import FS_MGAUSS_PER_COUNT, UT_PER_MGAUSS

MAGIC = bytes((117, 84))  # "uT"
FLOAT_COUNT = 16
PACKET_BYTES = len(MAGIC) + 4 * FLOAT_COUNT + 2  # 68
CRC_INIT = 0xFFFF
CRC_POLY_REFLECTED = 0xA001  # 0x8005 bit-reversed

MAG_UT_PER_RAW = 0.1  # MotionCal's UT_PER_COUNT: a Raw: magnetometer unit is 0.1 uT
MAG_MGAUSS_PER_RAW = MAG_UT_PER_RAW / UT_PER_MGAUSS  # = 1: the unit is exactly one mgauss
ACCEL_RAW_PER_G = 8192  # MotionCal's G_PER_COUNT = 1/8192
GYRO_RAW_PER_DPS = 16  # MotionCal's DEG_PER_SEC_PER_COUNT = 1/16
INT16_MIN, INT16_MAX = -32768, 32767

# MotionCal accepts an echoed value within 0.0001 + 0.00003 x |sent| (is_float_ok).
ECHO_ABS = 1e-4
ECHO_REL = 3e-5
SOFT_IRON_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # packet floats 10..15
ECHO_DECIMALS = 4  # what a board must print for MotionCal's check to pass (format_echo)
CAL1_VALUES = 10  # accel offsets 3, gyro offsets 3, mag offsets 3 (uT), field (uT)
CAL2_VALUES = 9  # soft iron, row-major

CR, LF = 0x0D, 0x0A
READ_SLICE_S = 0.02
MAX_LINE_BYTES = 512  # longer without a CR: not a MotionCal line


class MotionCalError(IronfitError):
    """A packet or a line that breaks MotionCal's format, or a peer that did not answer."""

    status = "motioncal"


# ---- the CRC ------------------------------------------------------------------------------


def crc16(data: bytes, crc: int = CRC_INIT) -> int:
    """CRC-16/MODBUS of `data`, continuing from `crc` (MotionCal's and the receivers' crc16)."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ CRC_POLY_REFLECTED if crc & 1 else crc >> 1
    return crc


# ---- the calibration packet --------------------------------------------------------------


def _vector(values: Sequence[float], size: int, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: {size} finite numbers expected")
    return v


@dataclass(frozen=True)
class MotionCalCalibration:
    """What MotionCal sends, in its units. MotionCal itself sends zero accel/gyro offsets
    (Adafruit_Sensor_Calibration reads them as m/s^2 and rad/s)."""

    mag_offsets_ut: np.ndarray  # V, 3, microtesla
    field_ut: float  # B, microtesla
    soft_iron: np.ndarray  # W, 3x3 symmetric, dimensionless (determinant about 1)
    accel_offsets: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_offsets: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def floats(self) -> list[float]:
        """The 16 numbers in packet order."""
        w = np.asarray(self.soft_iron, dtype=float)
        return [
            *map(float, self.accel_offsets),
            *map(float, self.gyro_offsets),
            *map(float, self.mag_offsets_ut),
            float(self.field_ut),
            *(float(w[i, j]) for i, j in SOFT_IRON_ORDER),
        ]

    @classmethod
    def from_floats(cls, values: Sequence[float]) -> MotionCalCalibration:
        v = _vector(values, FLOAT_COUNT, "packet floats")
        xx, yy, zz, xy, xz, yz = v[10:16]
        soft = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        return cls(v[6:9].copy(), float(v[9]), soft, v[0:3].copy(), v[3:6].copy())

    def cal1(self) -> list[float]:
        """The values the board echoes in `Cal1:`."""
        return self.floats()[:CAL1_VALUES]

    def cal2(self) -> list[float]:
        """The values the board echoes in `Cal2:` (the full matrix, row-major)."""
        return [float(v) for v in np.asarray(self.soft_iron, dtype=float).ravel()]

    def apply(self, raw_mag: np.ndarray) -> np.ndarray:
        """MotionCal's apply_calibration(): W (0.1 raw - V), microtesla, for n x 3 raw units."""
        x = np.asarray(raw_mag, dtype=float) * MAG_UT_PER_RAW - self.mag_offsets_ut
        return x @ np.asarray(self.soft_iron, dtype=float).T

    def as_float32(self) -> MotionCalCalibration:
        """The calibration as a receiver holds it (each number rounded to float32)."""
        return MotionCalCalibration.from_floats(np.float32(self.floats()).astype(float))


def build_packet(cal: MotionCalCalibration) -> bytes:
    """The 68-byte packet MotionCal sends for `cal`."""
    values = cal.floats()
    if not all(math.isfinite(v) for v in values):
        raise ValueError("a MotionCal packet carries finite numbers only")
    body = MAGIC + struct.pack("<16f", *values)
    return body + struct.pack("<H", crc16(body))


def parse_packet(data: bytes) -> MotionCalCalibration:
    """The calibration of one whole packet; MotionCalError says what is wrong with it."""
    if len(data) != PACKET_BYTES:
        raise MotionCalError(f"a MotionCal packet is {PACKET_BYTES} bytes, got {len(data)}")
    if data[:2] != MAGIC:
        raise MotionCalError(
            f"a MotionCal packet starts with bytes 117 84, got {data[0]} {data[1]}"
        )
    (sent,) = struct.unpack("<H", data[-2:])
    computed = crc16(data[:-2])
    if sent != computed:
        raise MotionCalError(
            f"CRC mismatch: the packet says 0x{sent:04X}, its bytes give 0x{computed:04X}"
        )
    values = struct.unpack("<16f", data[2:-2])
    if not all(math.isfinite(v) for v in values):
        raise MotionCalError("the packet holds a NaN or an infinity")
    return MotionCalCalibration.from_floats(values)


class PacketReceiver:
    """A receiver's byte-by-byte view, as MotionCal's example sketches implement it.

    Bytes before the magic are skipped; a 68-byte candidate with a bad CRC is
    searched for a later 117 84 to resynchronise from, so a packet that follows
    garbage or a broken packet is still found. The firmware's MotionCal mode
    should behave the same; this is its reference.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.rejected = 0  # candidates whose CRC failed

    def feed(self, data: bytes) -> list[MotionCalCalibration]:
        found = []
        for byte in data:
            if not self._buf and byte != MAGIC[0]:
                continue
            if len(self._buf) == 1 and byte != MAGIC[1]:
                self._buf.clear()
                if byte == MAGIC[0]:
                    self._buf.append(byte)
                continue
            self._buf.append(byte)
            if len(self._buf) == PACKET_BYTES:
                found.extend(self._complete())
        return found

    def _complete(self) -> list[MotionCalCalibration]:
        candidate = bytes(self._buf)
        if crc16(candidate) == 0:
            self._buf.clear()
            try:
                return [parse_packet(candidate)]
            except MotionCalError:  # good CRC around a NaN: not a calibration
                self.rejected += 1
                return []
        self.rejected += 1
        start = candidate.find(MAGIC, 1)
        tail = candidate[start:] if start > 0 else candidate[-1:]
        self._buf = bytearray(tail if tail[:1] == MAGIC[:1] else b"")
        return []


# ---- the text lines -------------------------------------------------------------------------

_INT = re.compile(r"-?\d+")
_DECIMAL = re.compile(r"-?(?:\d+\.\d*|\.\d+)")  # MotionCal's parser needs the point


@dataclass(frozen=True)
class RawSample:
    """One `Raw:` line, in MotionCal's units."""

    accel: tuple[int, int, int]  # 8192 per g
    gyro: tuple[int, int, int]  # 16 per deg/s
    mag: tuple[int, int, int]  # 10 per uT: 1 mgauss each

    def values(self) -> tuple[int, ...]:
        return (*self.accel, *self.gyro, *self.mag)


@dataclass(frozen=True)
class CalEcho:
    """A `Cal1:` or `Cal2:` line."""

    kind: str  # "Cal1" or "Cal2"
    values: tuple[float, ...]


def format_raw_line(sample: RawSample) -> str:
    """`Raw:...` with CR LF: MotionCal ends a line at the CR (Arduino's println sends both)."""
    values = sample.values()
    if any(not INT16_MIN <= v <= INT16_MAX for v in values):
        raise ValueError(f"Raw: values are int16, got {values}")
    return "Raw:" + ",".join(str(int(v)) for v in values) + "\r\n"


def format_echo(cal: MotionCalCalibration) -> str:
    """The two echo lines a board sends, with ECHO_DECIMALS decimals.

    MotionCal accepts 0.0001 + 0.00003 |v| of error: 4 decimals (at most 0.00005
    off) always pass; the 3 that PJRC's sketches print for Cal1 fail for any
    offset below about 13 uT that does not happen to round well.
    """
    cal1 = ",".join(f"{v:.{ECHO_DECIMALS}f}" for v in np.float32(cal.cal1()))
    cal2 = ",".join(f"{v:.{ECHO_DECIMALS}f}" for v in np.float32(cal.cal2()))
    return f"Cal1:{cal1}\r\nCal2:{cal2}\r\n"


def _fields(text: str, tag: str, count: int, pattern: re.Pattern[str]) -> list[str]:
    body = text[len(tag) + 1 :]
    fields = body.split(",")
    if len(fields) != count:
        raise MotionCalError(f"{tag}: {count} values expected, got {len(fields)} in {text!r}")
    bad = [f for f in fields if not pattern.fullmatch(f)]
    if bad:
        raise MotionCalError(f"{tag}: {bad[0]!r} is not a number MotionCal reads, in {text!r}")
    return fields


def parse_line(text: str) -> RawSample | CalEcho | None:
    """A MotionCal line (without its CR and LF), None for any other line.

    As strict as MotionCal's parser: no spaces, int16 decimals in `Raw:`, and
    decimals with a point in `Cal1:`/`Cal2:` (MotionCal misreads one without).
    """
    if text.startswith("Raw:"):
        raw = [int(f) for f in _fields(text, "Raw", 9, _INT)]
        if any(not INT16_MIN <= v <= INT16_MAX for v in raw):
            raise MotionCalError(f"Raw: a value outside int16 in {text!r}")
        return RawSample(
            (raw[0], raw[1], raw[2]), (raw[3], raw[4], raw[5]), (raw[6], raw[7], raw[8])
        )
    for tag, count in (("Cal1", CAL1_VALUES), ("Cal2", CAL2_VALUES)):
        if text.startswith(tag + ":"):
            return CalEcho(tag, tuple(float(f) for f in _fields(text, tag, count, _DECIMAL)))
    return None


def echo_ok(echoed: Sequence[float], sent: Sequence[float]) -> bool:
    """MotionCal's is_float_ok() on every value."""
    return len(echoed) == len(sent) and all(
        abs(e - s) <= ECHO_ABS + abs(s) * ECHO_REL
        for e, s in zip(np.float32(echoed), np.float32(sent))
    )


# ---- units and conventions -------------------------------------------------------------------


def ut_per_count(fs: int) -> float:
    """Microtesla per LSM303D count at full scale `fs` gauss."""
    if fs not in FS_MGAUSS_PER_COUNT:
        raise ValueError(f"full scale {fs!r}: one of {tuple(FS_MGAUSS_PER_COUNT)} gauss")
    return FS_MGAUSS_PER_COUNT[fs] * UT_PER_MGAUSS


def to_motioncal(
    a_inv: np.ndarray, b: np.ndarray, field_counts: float, fs: int
) -> MotionCalCalibration:
    """Our calibration (A_inv 1/count, b and field in counts at +-fs gauss) in MotionCal's terms."""
    u = ut_per_count(fs)
    return MotionCalCalibration(
        mag_offsets_ut=np.asarray(b, dtype=float) * u,
        field_ut=float(field_counts) * u,
        soft_iron=float(field_counts) * np.asarray(a_inv, dtype=float),
    )


def from_motioncal(cal: MotionCalCalibration, fs: int) -> tuple[np.ndarray, np.ndarray, float]:
    """MotionCal's calibration as ours at +-fs gauss: (A_inv 1/count, b counts, field counts).

    W (0.1 raw - V) has magnitude B in uT, so A_inv = W / (B / u) maps to the
    unit sphere; W must be symmetric (the packet carries only its upper half).
    """
    if not cal.field_ut > 0:
        raise MotionCalError(f"the field must be positive, got {cal.field_ut:g} uT")
    w = np.asarray(cal.soft_iron, dtype=float)
    if not np.allclose(w, w.T, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(w))))):
        raise MotionCalError("the soft-iron matrix is not symmetric")
    u = ut_per_count(fs)
    field_counts = cal.field_ut / u
    return w / field_counts, np.asarray(cal.mag_offsets_ut, dtype=float) / u, field_counts


def raw_sample(
    mag_counts: Sequence[float], accel_counts: Sequence[float], fs: int, accel_counts_per_g: float
) -> RawSample:
    """A `Raw:` sample from LSM303D counts: the magnetometer in mgauss (= 0.1 uT), the
    accelerometer at 8192 per g, no gyroscope (zeros). Rounded, and clipped to int16."""
    mag = np.rint(
        np.asarray(mag_counts, dtype=float) * FS_MGAUSS_PER_COUNT[fs] / MAG_MGAUSS_PER_RAW
    )
    acc = np.rint(np.asarray(accel_counts, dtype=float) * ACCEL_RAW_PER_G / accel_counts_per_g)
    m = np.clip(mag, INT16_MIN, INT16_MAX).astype(int)
    a = np.clip(acc, INT16_MIN, INT16_MAX).astype(int)
    return RawSample(
        (int(a[0]), int(a[1]), int(a[2])), (0, 0, 0), (int(m[0]), int(m[1]), int(m[2]))
    )


def mag_counts_of(samples: Sequence[RawSample], fs: int) -> np.ndarray:
    """The magnetometer of `Raw:` samples back in counts at +-fs gauss, n x 3 (floats)."""
    raw = np.array([s.mag for s in samples], dtype=float).reshape(-1, 3)
    return raw * MAG_MGAUSS_PER_RAW / FS_MGAUSS_PER_COUNT[fs]


# ---- MotionCal against a board on a serial port -------------------------------------------------


class Port(Protocol):
    """What MotionCalPeer needs of a port (a pyserial Serial, or a test's fake)."""

    def read(self, size: int = ...) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...


@dataclass(frozen=True)
class Echo:
    cal1: tuple[float, ...]
    cal2: tuple[float, ...]

    def matches(self, cal: MotionCalCalibration) -> bool:
        return echo_ok(self.cal1, cal.cal1()) and echo_ok(self.cal2, cal.cal2())


class MotionCalPeer:
    """Plays MotionCal on `port`: reads lines as MotionCal does (a line ends at CR, LF is
    ignored), sends calibration packets, waits for the board's echo.

        peer = MotionCalPeer(serial.Serial(path, 115200, timeout=0.02))
        samples = peer.read_raw(200, timeout=10)
        cal = motioncal.to_motioncal(a_inv, b, field, fs=2)
        peer.send(cal)
        echo = peer.wait_echo(cal, timeout=5)
    """

    def __init__(self, port: Port, mid_stream: bool = False) -> None:
        """mid_stream: the peer opens the port on a running stream (as MotionCal does after
        the reset its open causes), so bytes already waiting are dropped and so is the
        first line, which may be the tail of one cut by the reset."""
        self.port = port
        self._buf = bytearray()
        self._skip_line = mid_stream
        flush = getattr(port, "reset_input_buffer", None) if mid_stream else None
        if flush is not None:
            flush()
        self.other_lines = 0  # complete lines that are not Raw:/Cal1:/Cal2:
        self.lf_only_lines = 0  # LF-ended text with no CR: MotionCal would never end them
        self.last_other = ""
        self.last_echo: Echo | None = None
        self._cal1: tuple[float, ...] | None = None

    def _read_chunk(self) -> bytes:
        waiting = getattr(self.port, "in_waiting", 0)
        return bytes(self.port.read(max(1, waiting)))

    def _next_line(self, deadline: float) -> str | None:
        while True:
            end = self._buf.find(bytes((CR,)))
            if end >= 0:
                raw = bytes(self._buf[:end]).replace(b"\n", b"")
                del self._buf[: end + 1]
                if self._skip_line:
                    self._skip_line = False
                    continue
                return raw.decode("latin-1")
            if len(self._buf) > MAX_LINE_BYTES:
                self.lf_only_lines += self._buf.count(LF)
                self._buf.clear()
            if time.monotonic() >= deadline:
                return None
            chunk = self._read_chunk()
            if not chunk:
                time.sleep(READ_SLICE_S / 4)
            self._buf += chunk

    def next_item(self, deadline: float) -> RawSample | CalEcho | None:
        """The next MotionCal line before `deadline`; other lines are counted and skipped.
        A malformed Raw:/Cal line raises MotionCalError (MotionCal would drop it silently)."""
        while (text := self._next_line(deadline)) is not None:
            item = parse_line(text)
            if item is not None:
                return item
            if text.strip():
                self.other_lines += 1
                self.last_other = text[:60]
        return None

    def _timeout(self, what: str, timeout: float) -> MotionCalError:
        hint = ""
        if self.lf_only_lines or bytes((LF,)) in self._buf.lstrip(b"\n"):
            hint = " (lines end with LF only: MotionCal needs CR or CR LF)"
        elif self.other_lines:
            hint = f" ({self.other_lines} other lines, the last {self.last_other!r})"
        return MotionCalError(f"no {what} within {timeout:.1f} s{hint}")

    def read_raw(self, count: int, timeout: float) -> list[RawSample]:
        """The next `count` Raw: samples (echo lines seen meanwhile are kept as last_echo)."""
        deadline = time.monotonic() + timeout
        samples: list[RawSample] = []
        while len(samples) < count:
            item = self.next_item(deadline)
            if item is None:
                raise self._timeout(f"{count} Raw: lines (got {len(samples)})", timeout)
            if isinstance(item, RawSample):
                samples.append(item)
            else:
                self._note_echo(item)
        return samples

    def send(self, cal: MotionCalCalibration) -> bytes:
        """Write the packet for `cal`; returns its bytes."""
        packet = build_packet(cal)
        self.port.write(packet)
        return packet

    def _note_echo(self, echo: CalEcho) -> None:
        if echo.kind == "Cal1":
            self._cal1 = echo.values
        elif self._cal1 is not None:
            self.last_echo = Echo(self._cal1, echo.values)

    def wait_echo(self, cal: MotionCalCalibration, timeout: float) -> Echo:
        """Read until a Cal1:/Cal2: pair matches `cal` by MotionCal's test; MotionCalError
        (with the last pair seen) if none does in time."""
        deadline = time.monotonic() + timeout
        self._cal1, self.last_echo = None, None
        while True:
            item = self.next_item(deadline)
            if item is None:
                seen = f"; last echo {self.last_echo}" if self.last_echo else ""
                raise MotionCalError(
                    f"no Cal1:/Cal2: echo matching the calibration sent within {timeout:.1f} s"
                    f"{seen}"
                )
            if isinstance(item, CalEcho):
                self._note_echo(item)
                if item.kind == "Cal2" and self.last_echo and self.last_echo.matches(cal):
                    return self.last_echo
