"""The firmware (I2C adapter, driver, sketch, device) on the simulated board.

Runs every built image, build/avr/{uno,mega}/{ironfit,ironfit-wire}.elf (the
TWI adapter and the Wire adapter), in build/sim/ironfit-sim (the simulator's
own harness, `make sim`) with its virtual LSM303D, and checks what a host
sees on the serial port: the boot line, `s raw` samples of `stream raw 50`,
sensor events, and that bus faults never turn into wrong samples. Skipped
when the simulator is not built; an image that is not built (the Uno's does
not link while it is over its flash budget) is skipped here and fails
test_firmware_build.py.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import fwcheck
import pytest
import serial
from ironfit.simulator import SimOptions, Simulator

SIM = fwcheck.ROOT / "build" / "sim" / "ironfit-sim"
FIELD = (3000, -1500, 5000, 0, 0, 16384)  # counts at +-2 gauss / +-2 g
RAW = re.compile(r"^s raw (\d+) (-?\d+) (-?\d+) (-?\d+) (-?\d+) (-?\d+) (-?\d+) ([-SO]+)$")
WALL_LIMIT_S = 120.0  # wall seconds a run may take on a loaded machine
BOOT = "! boot fw=ironfit/0.1.0 proto=1 board={board} "

pytestmark = pytest.mark.skipif(not SIM.exists(), reason=f"{SIM} not built (make sim)")

IMAGES = list(fwcheck.IMAGES)


@pytest.fixture(params=IMAGES, ids=[f"{b}-{v}" for b, v in IMAGES])
def image(request: pytest.FixtureRequest) -> tuple[str, Path]:
    board, name = request.param
    elf = fwcheck.elf_path(board, name)
    if not elf.exists():
        pytest.skip(f"{elf.relative_to(fwcheck.ROOT)} not built")
    return board, elf


def run_board(
    elf: Path,
    *args: str,
    commands: tuple[str, ...] = ("stream raw 50",),
    wall_s: float = 1.5,
    await_sensor: bool = False,
) -> list[str]:
    """Lines the board sends in `wall_s` seconds of simulated time after the
    port opens (the open resets the board, like a Uno's DTR): simulated, not
    wall-clock, so a loaded machine sees the same lines. `commands` go out
    once the boot line is in or, with `await_sensor`, once the sensor works
    (the boot line says sensor=ok, or a later `! sensor ok`)."""
    options = SimOptions(firmware=elf, reset_on_open=True, extra_args=args)
    with Simulator(options, binary=SIM) as sim:
        port = serial.Serial(sim.port, 115200, timeout=0.05)
        try:
            start = sim.cycle()
            end_cycle = start + int(wall_s * fwcheck.F_CPU_HZ)
            give_up = time.monotonic() + WALL_LIMIT_S
            data = b""
            sent = False
            while sim.cycle() < end_cycle:
                assert time.monotonic() < give_up, f"no end within {WALL_LIMIT_S} s of wall time"
                data += port.read(4096)
                lines = data.split(b"\n")[:-1]
                ready = bool(lines) and (
                    not await_sensor or b" sensor=ok " in lines[0] or b"! sensor ok" in lines
                )
                if ready and not sent:
                    port.write("".join(f"{c}\n" for c in commands).encode("ascii"))
                    sent = True
            data += port.read(4096)
        finally:
            port.close()
    return data.decode("ascii", errors="replace").replace("\r", "").split("\n")[:-1]


def samples(lines: list[str]) -> Iterator[tuple[int, ...]]:
    for line in lines:
        m = RAW.match(line)
        if m:
            yield (*(int(g) for g in m.groups()[:7]), m.group(8))  # type: ignore[misc]


def other_lines(lines: list[str]) -> list[str]:
    """Lines after the boot line that are neither samples nor the stream's ok."""
    return [ln for ln in lines[1:] if not RAW.match(ln) and not ln.startswith("ok streaming")]


def test_boot_line_and_stream(image: tuple[str, Path]) -> None:
    board, elf = image
    lines = run_board(elf, "--field", ",".join(map(str, FIELD)))
    assert lines[0] == BOOT.format(board=board) + "sensor=ok cal=none addr=0x1d id=0x49"
    assert "ok streaming kind=raw rate=50" in lines
    got = list(samples(lines))
    assert len(got) >= 20
    assert all(s[1:7] == FIELD and s[7] == "-" for s in got)
    times = [s[0] for s in got]
    steps = [b - a for a, b in zip(times, times[1:])]
    assert all(18 <= d <= 22 for d in steps), steps  # 50 Hz magnetometer
    assert other_lines(lines) == []


def test_second_address(image: tuple[str, Path]) -> None:
    _, elf = image
    lines = run_board(elf, "--i2c-addr", "0x1E")
    assert lines[0].endswith("sensor=ok cal=none addr=0x1e id=0x49")
    assert len(list(samples(lines))) >= 10


def test_absent_sensor(image: tuple[str, Path]) -> None:
    board, elf = image
    lines = run_board(elf, "--fault", "absent", wall_s=1.0)
    assert lines[0] == BOOT.format(board=board) + "sensor=no_device cal=none"
    assert lines[1].startswith("err sensor")  # no stream without a sensor
    assert lines[2:] == []


def test_wrong_sensor(image: tuple[str, Path]) -> None:
    board, elf = image
    lines = run_board(elf, "--fault", "whoami=0x3c", wall_s=1.0)
    assert lines[0] == BOOT.format(board=board) + "sensor=wrong_id cal=none addr=0x1d id=0x3c"


def test_saturated_axis_is_flagged(image: tuple[str, Path]) -> None:
    _, elf = image
    got = list(samples(run_board(elf, "--fault", "saturated=z")))
    assert got and all(s[3] in (-32768, 32767) and s[7] == "S" for s in got)


def test_no_data_ready_is_reported(image: tuple[str, Path]) -> None:
    _, elf = image
    lines = run_board(elf, "--fault", "no-data-ready", wall_s=1.0)
    assert lines[0].endswith("sensor=ok cal=none addr=0x1d id=0x49")
    assert "! sensor err=no_data" in lines
    assert not list(samples(lines))


def ramp_csv(tmp_path: Path, n: int = 3000) -> Path:
    # mx counts up, so a repeated, skipped or garbled sample shows.
    path = tmp_path / "ramp.csv"
    rows = [f"{i},{-i},{1000 + i},{i},{2 * i},16384" for i in range(n)]
    path.write_text("mx,my,mz,ax,ay,az\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("after", [0, 3, 4, 6, 9])
def test_bus_faults_never_give_wrong_samples(
    image: tuple[str, Path], tmp_path: Path, after: int
) -> None:
    # Every 13th transaction breaks from byte `after` on: an address NACK
    # (0), a floated status byte (3), a floated burst (4, 6, 9). The count
    # runs from power-on, so the boot after the port's reset may hit one and
    # the sketch configures the sensor again a second later: the stream is
    # asked for once the sensor works.
    _, elf = image
    fault = [f"--fault=nack-after={after}", "--fault=nack-every=13"]
    lines = run_board(elf, "--data", str(ramp_csv(tmp_path)), *fault, wall_s=2.5, await_sensor=True)
    got = list(samples(lines))
    assert len(got) >= 20
    mx = [s[1] for s in got]
    for s in got:
        i = s[1]
        assert s[2:4] == (-i, 1000 + i), s  # a consistent row of the recording
    assert all(b > a for a, b in zip(mx, mx[1:])), "a sample repeated or went back"
    assert not [ln for ln in other_lines(lines) if not ln.startswith(("! sensor", "err sensor"))]
