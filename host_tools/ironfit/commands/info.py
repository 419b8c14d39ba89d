"""`ironfit info`: what the board is, how it is set, and which calibration it uses and stores."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..device import (
    Board,
    CalFields,
    Line,
    ProtocolError,
    Reply,
    cal_fields,
    field_of,
    fields_as_numbers,
    parse_float,
    parse_int,
)
from ..ports import add_port_arguments, connect
from . import Outcome

HELP = "show the board: firmware, sensor, settings, calibration in use and stored"
DESCRIPTION = """\
Connect to the board and show its firmware and protocol version, the
sensor's status, the settings (full scales, data rate, autosave, progress),
the calibration in use (with A_inv and b) and the one stored in EEPROM.

Exit status: 0 ok, 1 the board reported an error, 2 no usable board
(port missing or busy, no answer, another firmware or protocol version).
"""


@dataclass(frozen=True)
class BoardInfo:
    """The `info` reply, typed (docs/PROTOCOL.md, `info`)."""

    firmware: str
    protocol: int
    board: str  # uno | mega
    als: bool  # its fits remove the noise bias (`* fit als=on`; absent in older firmware)
    sensor: str  # ok or a sensor status code
    sensor_addr: str  # 0x1d
    sensor_id: str  # 0x49
    mag_fs: int  # gauss
    mag_odr_hz: float  # 3.125 .. 100
    mag_mgauss_per_count: float
    accel_fs: int  # g
    accel_odr_hz: float
    cal_active: CalFields
    cal_stored: CalFields | None

    @property
    def max_stream_hz(self) -> int:
        """The fastest stream rate: the data rate as the protocol names it (3.125 -> 3)."""
        return int(self.mag_odr_hz)


def _cal_line(reply: Reply, which: str) -> Line:
    for line in reply.lines("cal"):
        if line.words[1:2] == (which,):
            return line
    raise ProtocolError(f"the reply to `info` has no `* cal {which}` line")


def parse_info(reply: Reply) -> BoardInfo:
    sensor = reply.line("sensor")
    mag = reply.line("mag")
    accel = reply.line("accel")
    stored = _cal_line(reply, "stored")
    return BoardInfo(
        firmware=" ".join(reply.line("fw").words[1:]),
        protocol=parse_int(reply.line("proto").words[1], "proto"),
        board=" ".join(reply.line("board").words[1:]),
        als=_als(reply),
        sensor=sensor.args[1] if len(sensor.args) > 1 else "?",
        sensor_addr=sensor.fields.get("addr", "?"),
        sensor_id=sensor.fields.get("id", "?"),
        mag_fs=parse_int(field_of(mag, "fs"), mag.text),
        mag_odr_hz=parse_float(field_of(mag, "odr"), mag.text),
        mag_mgauss_per_count=parse_float(field_of(mag, "sens"), mag.text),
        accel_fs=parse_int(field_of(accel, "fs"), accel.text),
        accel_odr_hz=parse_float(field_of(accel, "odr"), accel.text),
        cal_active=cal_fields(_cal_line(reply, "active")),
        cal_stored=None if stored.words[2:3] == ("none",) else cal_fields(stored),
    )


def _als(reply: Reply) -> bool:
    """`* fit als=on|off`; firmware before the line had no noise-bias correction."""
    fit = reply.lines("fit")
    if not fit:
        return False
    word = fit[0].fields.get("als")
    if word not in ("on", "off"):
        raise ProtocolError(f"`* fit` line without als=on|off: {fit[0].text!r}")
    return word == "on"


def board_info(board: Board) -> BoardInfo:
    """The handshake's info (asked again if there was no handshake)."""
    return parse_info(board.info or board.check_command("info"))


@dataclass(frozen=True)
class ActiveCal:
    """`cal get`: the calibration in use with its matrix and offsets."""

    fields: CalFields
    a_inv: np.ndarray  # 3x3, 1 / count
    b: np.ndarray  # counts


def active_cal(board: Board) -> ActiveCal:
    reply = board.check_command("cal get")
    return ActiveCal(
        cal_fields(_cal_line(reply, "active")),
        np.array(reply.line("A_inv").floats(9)).reshape(3, 3),
        np.array(reply.line("b").floats(3)),
    )


def settings(board: Board) -> dict[str, Any]:
    """`config`: every setting, numbers as numbers."""
    reply = board.check_command("config")
    return fields_as_numbers({d.words[0]: d.words[1] for d in reply.data if len(d.words) == 2})


def _cal_json(cal: CalFields | None) -> dict[str, Any] | None:
    return None if cal is None else cal.to_json()


def describe(board: Board) -> dict[str, Any]:
    """Everything `ironfit info --json` prints."""
    info = board_info(board)
    active = active_cal(board)
    in_use = {**info.cal_active.to_json(), "A_inv": active.a_inv.tolist(), "b": active.b.tolist()}
    return {
        "status": "ok",
        "port": board.name,
        "firmware": info.firmware,
        "protocol": info.protocol,
        "board": info.board,
        "als": info.als,
        "sensor": {"status": info.sensor, "addr": info.sensor_addr, "id": info.sensor_id},
        "mag": {
            "fs_gauss": info.mag_fs,
            "odr_hz": info.mag_odr_hz,
            "mgauss_per_count": info.mag_mgauss_per_count,
        },
        "accel": {"fs_g": info.accel_fs, "odr_hz": info.accel_odr_hz},
        "settings": settings(board),
        "cal_active": in_use,
        "cal_stored": _cal_json(info.cal_stored),
    }


def cal_summary(cal: dict[str, Any] | None) -> str:
    """One line for a calibration's fields (the `cal_active`/`cal_stored` objects)."""
    if cal is None:
        return "none"
    if cal["model"] == "identity":
        return "none (identity: raw counts pass unchanged)"
    saved = f"saved, seq {cal['seq']}" if cal["saved"] else "not saved"
    return (
        f"{cal['model']}, field {cal['field']:.1f} counts ({cal['field_uT']:.2f} uT), "
        f"residual {100 * cal['residual_rms']:.2f} %, coverage {100 * cal['coverage']:.1f} %, "
        f"{cal['n']} samples, made at +-{cal['fs']} gauss by the {cal['source']}; {saved}"
    )


def summary(d: dict[str, Any]) -> str:
    mag, accel, sensor, cal = d["mag"], d["accel"], d["sensor"], d["cal_active"]
    lines = [
        f"board         {d['board']} on {d['port']}: ironfit {d['firmware']}, "
        f"protocol {d['protocol']}",
        "fit           " + ("noise-bias correction (ALS) on" if d["als"] else "plain (no ALS)"),
        f"sensor        {sensor['status']} (address {sensor['addr']}, id {sensor['id']})",
        f"magnetometer  +-{mag['fs_gauss']} gauss, {mag['odr_hz']:g} Hz, "
        f"{mag['mgauss_per_count']:.3f} mgauss per count",
        f"accelerometer +-{accel['fs_g']} g, {accel['odr_hz']:g} Hz",
        "settings      " + ", ".join(f"{k} {v}" for k, v in d["settings"].items()),
        f"in use        {cal_summary(cal)}",
    ]
    if cal["model"] != "identity":
        rows = np.array2string(
            np.array(cal["A_inv"]), separator=", ", formatter={"float_kind": lambda v: f"{v: .6e}"}
        )
        lines.append(f"  b     = {np.array2string(np.array(cal['b']), separator=', ')} (counts)")
        lines.append("  A_inv = " + rows.replace("\n", "\n          ") + " (1 / count)")
    lines.append(f"stored        {cal_summary(d['cal_stored'])}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object (docs/CLI.md)")


def run(args: argparse.Namespace) -> Outcome:
    with connect(args) as board:
        data = describe(board)
    return Outcome(data=data, text=summary(data))
