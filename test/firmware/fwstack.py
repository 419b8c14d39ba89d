"""Static RAM plus the deepest stack of the firmware during full calibrations
on the simulated board.

The Uno has 2,048 bytes of RAM: static data (.data + .bss + .noinit) from
the bottom, the stack from the top. This runs the firmware in
build/sim/ironfit-sim with --track-stack on a synthetic recording that
covers every direction (so every solve goes all the way through), and drives
it over the serial port like a host would:

  1. `cal start full 300`, then wait for the collection's own end (`! cal done`);
  2. `cal start` (auto, no target), wait for 300 samples, `cal stop`;
  3. `cal save` (the record's deepest path: a save over a stored calibration).

The simulator's stats then give the deepest stack seen over the whole run
(boot, sampling, line handling, both solves, the EEPROM save).

Run as a script it prints the figures for every built firmware:
    .venv/bin/python test/firmware/fwstack.py
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import fwcheck
import serial
from ironfit.simulator import SimOptions, Simulator

SIM = fwcheck.ROOT / "build" / "sim" / "ironfit-sim"

# The Uno's budget: static RAM plus the deepest stack, bytes, of 2,048 (the
# rest is the margin for interrupts nesting deeper than seen here).
UNO_RAM_PLUS_STACK_MAX_BYTES = 1900

SAMPLES = 300  # per collection (docs/PROTOCOL.md: cal start MODEL N)
LINE_TIMEOUT_S = 60.0  # wall seconds for one answer (a solve included)


@dataclass(frozen=True)
class StackFigures:
    static_ram: int  # bytes: .data + .bss + .noinit
    max_stack: int  # bytes: RAMEND - lowest stack pointer seen
    solve_stack: int  # bytes: deepest stack inside a solve (IFIT_MARK_SOLVE), 0 if not marked

    @property
    def total(self) -> int:
        return self.static_ram + self.max_stack


def recording(path: Path, rows: int = 400) -> Path:
    """A soft- and hard-iron ellipsoid sampled over the whole sphere (a
    Fibonacci spiral), counts at +-2 gauss, accelerometer level."""
    scale = (5200.0, 6100.0, 4700.0)  # semi-axes, counts (about 0.4-0.5 gauss)
    offset = (350.0, -820.0, 140.0)  # hard iron, counts
    golden = math.pi * (3.0 - math.sqrt(5.0))
    lines = ["mx,my,mz,ax,ay,az"]
    for i in range(rows):
        z = 1.0 - 2.0 * (i + 0.5) / rows
        r = math.sqrt(1.0 - z * z)
        u = (r * math.cos(golden * i), r * math.sin(golden * i), z)
        m = [round(offset[k] + scale[k] * u[k]) for k in range(3)]
        lines.append(f"{m[0]},{m[1]},{m[2]},0,0,16384")
    path.write_text("\n".join(lines) + "\n")
    return path


class Link:
    """Line-level access to the board's serial port."""

    def __init__(self, port: str) -> None:
        self.port = serial.Serial(port, 115200, timeout=0.1)
        self.buf = b""

    def close(self) -> None:
        self.port.close()

    def send(self, line: str) -> None:
        self.port.write(line.encode("ascii") + b"\n")

    def next_line(self, deadline: float) -> str | None:
        while b"\n" not in self.buf:
            if time.monotonic() > deadline:
                return None
            self.buf += self.port.read(256)
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode("ascii", errors="replace").rstrip("\r")

    def wait_for(self, prefixes: tuple[str, ...], what: str) -> str:
        """The next line starting with one of `prefixes` (other lines are skipped)."""
        deadline = time.monotonic() + LINE_TIMEOUT_S
        while True:
            line = self.next_line(deadline)
            if line is None:
                raise AssertionError(f"no {what} within {LINE_TIMEOUT_S} s")
            if line.startswith(prefixes):
                return line

    def command(self, line: str) -> str:
        """Send a command; its final line (`ok ...` or `err ...`)."""
        self.send(line)
        return self.wait_for(("ok", "err"), f"answer to `{line}`")

    def handshake(self) -> None:
        deadline = time.monotonic() + LINE_TIMEOUT_S
        while time.monotonic() < deadline:
            self.send("ping")
            end = time.monotonic() + 0.5
            while (line := self.next_line(end)) is not None:
                if line == "ok pong":
                    return
        raise AssertionError("the board never answered ping")


def calibrate(link: Link) -> None:
    """The three steps of the module docstring; fails on any error answer."""
    link.handshake()
    answer = link.command(f"cal start full {SAMPLES}")
    assert answer.startswith("ok collecting"), answer
    event = link.wait_for(("! cal done", "! cal failed"), "end of the collection")
    assert event.startswith("! cal done status=ok"), event
    answer = link.command("cal start")
    assert answer.startswith("ok collecting"), answer
    while True:
        progress = link.wait_for(("p n=",), "progress line")
        if int(progress.split()[1][2:]) >= SAMPLES:
            break
    answer = link.command("cal stop")
    assert answer.startswith("ok model="), answer
    answer = link.command("cal save")
    assert answer.startswith("ok saved"), answer


def measure(elf: Path, workdir: Path) -> StackFigures:
    """Runs the calibrations on `elf` in the simulator and reads the figures."""
    options = SimOptions(
        firmware=elf, data=recording(workdir / "sphere.csv"), loop=True, track_stack=True
    )
    with Simulator(options, binary=SIM) as sim:
        link = Link(sim.port)
        try:
            calibrate(link)
        finally:
            link.close()
        stats = sim.stats()
    solve = stats["markers"]["sections"].get("3", {})  # IFIT_MARK_SOLVE
    return StackFigures(
        static_ram=fwcheck.sizes(fwcheck.read_elf(elf)).ram,
        max_stack=int(stats["stack"]["max_depth_bytes"]),
        solve_stack=int(solve.get("max_stack_bytes", 0)),
    )


def report() -> int:
    if not SIM.exists():
        print(f"missing {SIM} (make sim)")
        return 1
    print("static RAM + deepest stack during calibrations (bytes)")
    print(f"{'firmware':<34} {'static':>6} {'stack':>6} {'total':>6}  budget")
    status = 0
    for elf in fwcheck.firmware_elfs():
        with tempfile.TemporaryDirectory() as tmp:
            f = measure(elf, Path(tmp))
        name = str(elf.relative_to(fwcheck.ROOT))
        if fwcheck.board_of(elf) == "uno" and elf.stem in fwcheck.BUDGET_IMAGES:
            ok = f.total <= UNO_RAM_PLUS_STACK_MAX_BYTES
            note = f"<= {UNO_RAM_PLUS_STACK_MAX_BYTES}: {'ok' if ok else 'OVER'}"
            status |= 0 if ok else 1
        else:
            note = "(no budget)"
        print(f"{name:<34} {f.static_ram:>6} {f.max_stack:>6} {f.total:>6}  {note}")
    return status


if __name__ == "__main__":
    sys.exit(report())
