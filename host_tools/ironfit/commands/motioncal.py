"""`ironfit motioncal`: put the board in MotionCal mode (or take it out) for PJRC's MotionCal."""

from __future__ import annotations

import argparse
from typing import Any

from .. import motioncal
from ..device import Board
from ..errors import EXIT_FIT_FAILED, InputError, IronfitError
from ..ports import add_port_arguments, connect
from . import Outcome
from .info import board_info, cal_summary

HELP = "switch the board's MotionCal mode on (Raw: lines, Send Cal received) or off"
DESCRIPTION = """\
MotionCal (PJRC's calibration GUI) reads `Raw:` lines and sends its
calibration back as a 68-byte packet. This command switches the board into
that mode (`stream motioncal RATE`, docs/PROTOCOL.md), checks that `Raw:`
lines come, and leaves: close it, open MotionCal on the same port, turn the
board through every direction, press "Send Cal". The board checks the
calibration, uses it, saves it to EEPROM and echoes it (MotionCal's tick).
The mode is kept across resets (opening the port resets an Uno) until
`ironfit motioncal --off`. docs/MOTIONCAL.md has the details.

Exit status: 0 ok, 1 the board refused (sensor failing) or sent no Raw:
lines, 2 no usable board.
"""

class NoRawLinesError(IronfitError):
    """The board took the mode but sent no Raw: lines (no sensor samples)."""

    status = "no_raw_lines"
    exit_code = EXIT_FIT_FAILED


CHECK_LINES = 3  # Raw: lines that must arrive before the mode counts as on
CHECK_TIMEOUT_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)
    parser.add_argument(
        "--rate", type=int, default=0, metavar="HZ",
        help="Raw: lines per second, 1..the data rate (default: the data rate, 50 Hz)",
    )  # fmt: skip
    parser.add_argument(
        "--off", action="store_true", help="end MotionCal mode (also for the next boot)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (docs/CLI.md)")


def switch_on(board: Board, rate: int) -> dict[str, Any]:
    top = board_info(board).max_stream_hz
    if not 0 <= rate <= top:
        raise InputError(f"--rate {rate}: 1..{top} Hz at the board's data rate")
    rate = rate or top
    board.check_command(f"stream motioncal {rate}")
    peer = motioncal.MotionCalPeer(board.port)  # type: ignore[arg-type]
    try:
        samples = peer.read_raw(CHECK_LINES, CHECK_TIMEOUT_S)
    except motioncal.MotionCalError as exc:
        message = f"MotionCal mode is on, but {exc}: is the sensor connected?"
        raise NoRawLinesError(message) from None
    last = samples[-1]
    raw = {"accel": list(last.accel), "gyro": list(last.gyro), "mag": list(last.mag)}
    return {"status": "ok", "mode": "motioncal", "rate_hz": rate, "port": board.name, "raw": raw}


def switch_off(board: Board) -> dict[str, Any]:
    board.check_command("stop")
    cal = board_info(board).cal_active.to_json()
    return {"status": "ok", "mode": "off", "port": board.name, "cal_active": cal}


def summary(d: dict[str, Any]) -> str:
    if d["mode"] == "off":
        return f"MotionCal mode off on {d['port']}; in use: {cal_summary(d['cal_active'])}"
    raw = d["raw"]
    return (
        f"MotionCal mode on at {d['rate_hz']} Hz on {d['port']} (kept across resets); "
        f"last Raw: mag {raw['mag']} mgauss, accel {raw['accel']} (8192 per g).\n"
        f"Close this, open MotionCal on {d['port']}, turn the board through every direction "
        f"and press Send Cal. Then: ironfit motioncal --off --port {d['port']}"
    )


def run(args: argparse.Namespace) -> Outcome:
    with connect(args) as board:
        data = switch_off(board) if args.off else switch_on(board, args.rate)
    return Outcome(data=data, text=summary(data))
