"""The native host board (build/native/ironfit-hostboard) through its two ports.

Run by `make test-hostboard` (which builds it first). These check the
program around the device logic (CSV sensor, EEPROM file, pty, signals); the
logic itself is tested by the GoogleTest suites test_device and test_shell.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import serial

ROOT = Path(__file__).resolve().parents[2]
HOSTBOARD = ROOT / "build" / "native" / "ironfit-hostboard"
SEED = ROOT.parent / "shared" / "data" / "lsm303d-seed-3000.csv"
GOOD_SET = "cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500"


@pytest.fixture(scope="module", autouse=True)
def built() -> None:
    if not HOSTBOARD.exists():
        pytest.fail(f"{HOSTBOARD} is missing: run `make hostboard` first")


def write_csv(path: Path, rows: list[tuple[int, ...]], header: str = "mx,my,mz,ax,ay,az") -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def run_stdio(lines: list[str], *args: str, timeout: float = 10.0) -> list[str]:
    """Sends the lines on stdin, returns every line of stdout (ends at EOF)."""
    proc = subprocess.run(
        [str(HOSTBOARD), *args],
        input="".join(line + "\n" for line in lines).encode(),
        capture_output=True,
        timeout=timeout,
        check=True,
    )
    return proc.stdout.decode().splitlines()


def finals(lines: list[str]) -> list[str]:
    return [line for line in lines if line.split(" ", 1)[0] in ("ok", "err")]


class PtyBoard:
    """A host board on a pseudo-terminal, opened with pyserial."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [str(HOSTBOARD), "--pty", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        assert self.proc.stdout is not None
        first = self.proc.stdout.readline().decode().split()
        assert first[0] == "pty", first
        self.path = first[1]
        self.port = serial.Serial(self.path, 115200, timeout=0.05)

    def lines_for(self, seconds: float) -> list[str]:
        out, buf = [], b""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            buf += self.port.read(4096)
            *done, buf = buf.split(b"\n")
            out += [d.decode() for d in done]
        return out

    def command(self, text: str, timeout: float = 2.0) -> list[str]:
        """The lines up to and including the final line of `text`."""
        self.port.write(text.encode() + b"\n")
        out, buf = [], b""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            buf += self.port.read(4096)
            *done, buf = buf.split(b"\n")
            for d in done:
                out.append(d.decode())
                if d.split(b" ", 1)[0] in (b"ok", b"err"):
                    return out
        raise AssertionError(f"no final line for {text!r}: {out}")

    def handshake(self) -> None:
        for _ in range(40):
            try:
                if self.command("ping", 0.25)[-1] == "ok pong":
                    return
            except AssertionError:
                pass
        raise AssertionError("no ok pong")

    def close(self) -> None:
        self.port.close()
        self.proc.terminate()
        self.proc.wait(timeout=5)


@pytest.fixture
def pty_board(tmp_path: Path) -> Iterator[PtyBoard]:
    rows = [(1000 + i, -2000 + 2 * i, 3000, 10, 20, 16384) for i in range(100)]
    board = PtyBoard("--csv", str(write_csv(tmp_path / "rec.csv", rows)))
    board.handshake()
    yield board
    board.close()


def test_answers_on_stdio_and_ends_with_the_input(tmp_path: Path) -> None:
    csv = write_csv(tmp_path / "rec.csv", [(1, 2, 3, 0, 0, 16384)])
    out = run_stdio(["ping", "info", "bogus", "", "cal status"], "--csv", str(csv))
    boot = "! boot fw=ironfit/0.1.0 proto=1 board=uno sensor=ok cal=none addr=0x1d id=0x49"
    assert out[0] == boot
    assert finals(out) == [
        "ok pong",
        "ok",
        "err unknown_command see help",
        "ok state=idle n=0 cov=0.0000 res=- model=auto gated=0",
    ]
    assert "* cal stored none" in out


def test_without_a_csv_the_sensor_is_absent() -> None:
    out = run_stdio(["stream raw", "cal start", "cal start host"], "--board", "mega")
    assert out[0].endswith("board=mega sensor=no_device cal=none")
    assert [f.split()[1] for f in finals(out)[:2]] == ["sensor", "sensor"]
    assert finals(out)[2].startswith("ok collecting")


def test_the_eeprom_file_keeps_a_saved_calibration(tmp_path: Path) -> None:
    ee = tmp_path / "ee.bin"
    out = run_stdio([GOOD_SET, "cal save"], "--eeprom", str(ee))
    assert finals(out) == ["ok set", "ok saved seq=0"]
    assert ee.stat().st_size == 1024
    out = run_stdio(["cal get"], "--eeprom", str(ee))
    assert out[0].endswith("cal=stored")
    assert out[1].startswith("* cal active model=sphere status=ok n=0 field=2.5e+03 ")
    assert out[3] == "* b 1e+02 -5e+01 2.5e+01"
    # another base address sees no record there
    out = run_stdio(["cal get"], "--eeprom", str(ee), "--eeprom-base", "512")
    assert out[0].endswith("cal=none")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--csv", "missing.csv"], "missing.csv: cannot open"),
        (["--board", "due"], "--board: uno or mega, not due"),
        (["--frob"], "unknown or incomplete option --frob"),
        (["--link", "x"], "--link needs --pty"),
        (["--eeprom-base", "1000"], "does not fit"),
    ],
)
def test_bad_options_are_clear_errors(args: list[str], message: str, tmp_path: Path) -> None:
    proc = subprocess.run([str(HOSTBOARD), *args], capture_output=True, cwd=tmp_path, timeout=5)
    assert proc.returncode == 2
    assert message in proc.stderr.decode()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("mx,my,mz\n1,2,3\n1,2\n", ":3: expected 3 values, found 2"),
        ("mx,my,mz\n1,2,40000\n", ":2: column 2: '40000' is not an int16 count"),
        ("a,b,c\n1,2,3\n", ":1: the header has no mx,my,mz columns"),
        ("1,2,3,4\n", ":1: without a header the file needs 3, 6 or 9 columns"),
        ("# only a comment\n", ": no data rows"),
        ("mx,my,mz\n1.5,2,3\n", ":2: column 0: '1.5' is not an int16 count"),
    ],
)
def test_bad_csv_files_name_the_line(text: str, message: str, tmp_path: Path) -> None:
    csv = tmp_path / "bad.csv"
    csv.write_text(text)
    proc = subprocess.run([str(HOSTBOARD), "--csv", str(csv)], capture_output=True, timeout=5)
    assert proc.returncode == 2
    assert f"{csv}{message}" in proc.stderr.decode()


def test_streams_the_recording_at_the_requested_rate(pty_board: PtyBoard) -> None:
    assert pty_board.command("stream raw 10")[-1] == "ok streaming kind=raw rate=10"
    lines = [line for line in pty_board.lines_for(1.5) if line.startswith("s raw ")]
    assert 12 <= len(lines) <= 17
    times = [int(line.split()[2]) for line in lines]
    assert all(80 <= b - a <= 120 for a, b in zip(times, times[1:]))
    for line in lines:
        w = line.split()
        mx, my, mz = int(w[3]), int(w[4]), int(w[5])
        assert 1000 <= mx < 1100 and my == -2000 + 2 * (mx - 1000) and mz == 3000
        assert w[6:] == ["10", "20", "16384", "-"]


def test_full_scale_changes_the_counts_and_saturates(tmp_path: Path) -> None:
    rows = [(20000, -1000, 40, 16384, 0, 0)]
    board = PtyBoard("--csv", str(write_csv(tmp_path / "big.csv", rows)))
    try:
        board.handshake()
        board.command("config mag_fs 4")
        board.command("config accel_fs 4")
        board.command("stream raw 10")
        w = next(x for x in board.lines_for(0.6) if x.startswith("s raw ")).split()
        assert w[3:10] == ["10000", "-500", "20", "8192", "0", "0", "-"]
        board.command("stop")
        board.command("config mag_fs 2")
        board.command("config accel_fs 2")
        board.command(GOOD_SET)  # 2 gauss, so counts stay as recorded: no saturation
        board.command("stream raw 10")
        w = next(x for x in board.lines_for(0.6) if x.startswith("s raw ")).split()
        assert w[3:10] == ["20000", "-1000", "40", "16384", "0", "0", "-"]
    finally:
        board.close()


def test_a_client_can_come_back(pty_board: PtyBoard) -> None:
    pty_board.port.close()
    port = serial.Serial(pty_board.path, 115200, timeout=0.5)
    port.write(b"ping\n")
    assert port.readline() == b"ok pong\n"
    port.close()
    pty_board.port = serial.Serial(pty_board.path, 115200, timeout=0.05)


def test_sighup_resets_the_board(pty_board: PtyBoard) -> None:
    assert pty_board.command("config progress 0")[-1] == "ok progress=0"
    pty_board.proc.send_signal(signal.SIGHUP)
    lines = pty_board.lines_for(0.5)
    assert any(line.startswith("! boot fw=ironfit/") for line in lines)
    assert "* progress 1" in pty_board.command("config")  # settings back to defaults


def test_progress_lines_while_collecting(pty_board: PtyBoard) -> None:
    assert pty_board.command("cal start")[-1].startswith("ok collecting")
    lines = [line for line in pty_board.lines_for(1.7) if line.startswith("p ")]
    assert 2 <= len(lines) <= 4
    assert lines[-1].split()[1].startswith("n=")


@pytest.mark.skipif(not SEED.exists(), reason="the seed recording is not in ../shared/data")
def test_feeding_the_seed_recording_agrees_with_the_numpy_reference(tmp_path: Path) -> None:
    from ironfit import reference  # the host tools' float64 reference

    mag = np.loadtxt(SEED, delimiter=",", dtype=np.int64)[:, 6:9]
    lines = ["cal start full host"] + [f"feed {x} {y} {z}" for x, y, z in mag]
    out = run_stdio([*lines, "cal stop", "cal get"], timeout=60)
    assert finals(out)[-2] == "ok model=full source=host"
    assert "* cal active model=identity" in out  # a host collection is only reported

    def numbers(prefix: str) -> np.ndarray:
        line = next(x for x in out if x.startswith(prefix))
        return np.array([float(v) for v in line.split()[2:]])

    a_inv, b = numbers("* A_inv "), numbers("* b ")
    ref = reference.fit(mag.astype(float), "full")
    assert ref.ok
    scale = np.abs(ref.a_inv).max()
    assert np.abs(a_inv.reshape(3, 3) - ref.a_inv).max() < 1e-4 * scale
    assert np.abs(b - ref.b).max() < 0.05  # counts


def test_the_link_option_makes_a_symlink(tmp_path: Path) -> None:
    link = tmp_path / "board"
    board = PtyBoard("--link", str(link))
    try:
        assert os.path.realpath(link) == board.path
        board.handshake()
    finally:
        board.close()
    assert not link.exists()
