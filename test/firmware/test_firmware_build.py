"""The firmware build (make firmware, make flash) and platformio.ini.

Run by `make test-firmware` after `make firmware`.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import fwcheck
import pytest

ROOT = fwcheck.ROOT
PIO = ROOT / ".venv" / "bin" / "pio"


def run_make(*args: str) -> subprocess.CompletedProcess[str]:
    # A clean environment: this may run under `make test`, whose MAKEFLAGS
    # (jobserver, -n, ...) must not leak into the make we inspect.
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    return subprocess.run(
        ["make", "--no-print-directory", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


# ---- the build ----------------------------------------------------------------


def test_both_firmwares_are_built() -> None:
    for board in fwcheck.BOARDS:
        assert fwcheck.elf_path(board).is_file(), f"{board}: run make firmware"
        assert fwcheck.hex_path(board).is_file(), f"{board}: run make firmware"


def our_sources() -> list[str]:
    found = sorted(ROOT.glob("src/*.c*")) + sorted(ROOT.glob("lib/*/src/*.c*"))
    return [str(p.relative_to(ROOT)) for p in found if p.suffix in (".c", ".cpp")]


@pytest.mark.parametrize("board", fwcheck.BOARDS)
def test_our_sources_compile_with_warnings_as_errors(board: str) -> None:
    sources = our_sources()
    assert "src/main.cpp" in sources and "src/wire_i2c.cpp" in sources
    for src in sources:
        obj = f"build/avr/{board}/ironfit/{src}.o"
        out = run_make("-n", "-B", obj)
        assert out.returncode == 0, out.stderr
        compile_lines = [ln for ln in out.stdout.splitlines() if f" -c {src} " in ln]
        assert len(compile_lines) == 1, out.stdout
        flags = compile_lines[0].split()
        for flag in ("-Wall", "-Wextra", "-Werror"):
            assert flag in flags, f"{src}: {flag} missing"


def test_warning_in_our_code_breaks_the_build(tmp_path: Path) -> None:
    # The same flags as the firmware's own objects: an unused variable must fail.
    out = run_make("-n", "-B", "build/avr/uno/ironfit/src/main.cpp.o")
    line = next(ln for ln in out.stdout.splitlines() if " -c src/main.cpp " in ln)
    flags = [f for f in line.split()[1:] if not f.startswith(("-MMD", "-o", "-c"))]
    flags = [f for f in flags if f not in ("src/main.cpp", "build/avr/uno/ironfit/src/main.cpp.o")]
    bad = tmp_path / "bad.cpp"
    bad.write_text("int f() { int unused = 1; return 0; }\n")
    res = subprocess.run(
        ["avr-g++", *flags, "-c", str(bad), "-o", str(tmp_path / "bad.o")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert res.returncode != 0 and "unused" in res.stderr


# ---- Intel HEX ----------------------------------------------------------------


@pytest.mark.parametrize("board", fwcheck.BOARDS)
def test_hex_holds_exactly_the_elf_flash_image(board: str) -> None:
    image = fwcheck.parse_intel_hex(fwcheck.hex_path(board).read_text())
    elf = fwcheck.read_elf(fwcheck.elf_path(board))
    flash = elf.flash_image()
    assert flash, "no flash contents in the ELF"
    assert image == flash
    assert len(image) == fwcheck.sizes(elf).flash


def test_hex_parser_reads_a_good_file() -> None:
    assert fwcheck.parse_intel_hex(":03000000010203F7\n:00000001FF\n") == {0: 1, 1: 2, 2: 3}


@pytest.mark.parametrize(
    "text",
    [
        ":03000000010203F8\n:00000001FF\n",  # checksum
        ":03000000010203F7\n",  # no end-of-file record
        ":00000001FF\n:03000000010203F7\n",  # data after end of file
        ":04000000010203F7\n:00000001FF\n",  # byte count
        "0300000001020307\n:00000001FF\n",  # no colon
        ":03000000010203F7\n:0100000001FE\n:00000001FF\n",  # address written twice
        ":03000000010203QQ\n:00000001FF\n",  # not hex
    ],
)
def test_hex_parser_rejects_damage(text: str) -> None:
    with pytest.raises(fwcheck.HexError):
        fwcheck.parse_intel_hex(text)


def test_extended_address_records() -> None:
    text = ":020000040001F9\n:01000000AA55\n:020000021000EC\n:01000100BB43\n:00000001FF\n"
    assert fwcheck.parse_intel_hex(text) == {0x10000: 0xAA, 0x10001: 0xBB}


# ---- make flash -----------------------------------------------------------------


@pytest.mark.parametrize("board", fwcheck.BOARDS)
def test_flash_prints_the_bootloader_command(board: str) -> None:
    out = run_make("-n", "flash", "PORT=/dev/ttyFAKE", f"BOARD={board}")
    assert out.returncode == 0, out.stderr
    # Other lines appear only if the HEX is out of date (its build commands).
    lines = [ln for ln in out.stdout.splitlines() if "avrdude" in ln]
    assert lines == [" ".join(fwcheck.flash_command(board, "/dev/ttyFAKE"))]


def test_flash_als_is_the_unos_als_image_and_refused_for_the_mega() -> None:
    out = run_make("-n", "flash", "PORT=/dev/ttyFAKE", "ALS=1")
    lines = [ln for ln in out.stdout.splitlines() if "avrdude" in ln]
    assert lines == [" ".join(fwcheck.flash_command("uno", "/dev/ttyFAKE", fwcheck.ALS_FIRMWARE))]
    mega = run_make("-n", "flash", "PORT=/dev/ttyFAKE", "ALS=1", "BOARD=mega")
    assert mega.returncode != 0 and "the Mega firmware has the correction already" in mega.stderr


def test_flash_board_defaults_to_uno() -> None:
    out = run_make("-n", "flash", "PORT=/dev/ttyFAKE")
    lines = [ln for ln in out.stdout.splitlines() if "avrdude" in ln]
    assert lines == [" ".join(fwcheck.flash_command("uno", "/dev/ttyFAKE"))]


@pytest.mark.parametrize("args", [(), ("PORT=",), ("BOARD=mega",)])
def test_flash_without_port_is_a_clear_error(args: tuple[str, ...]) -> None:
    out = run_make("-n", "flash", *args)
    assert out.returncode != 0
    assert "no serial port given" in out.stderr
    assert "make flash PORT=/dev/ttyACM0" in out.stderr
    assert "avrdude" not in out.stdout


def test_flash_unknown_board_is_a_clear_error() -> None:
    out = run_make("-n", "flash", "PORT=/dev/ttyFAKE", "BOARD=due")
    assert out.returncode != 0
    assert "unknown BOARD 'due'" in out.stderr
    assert "avrdude" not in out.stdout


def test_other_targets_do_not_need_port() -> None:
    assert run_make("-n", "firmware").returncode == 0


# ---- size budgets (Uno) ----------------------------------------------------------


@pytest.mark.parametrize("name", fwcheck.BUDGET_IMAGES)
def test_uno_within_budgets(name: str) -> None:
    s = fwcheck.sizes(fwcheck.read_elf(fwcheck.elf_path("uno", name)))
    flash_max, ram_max = fwcheck.UNO_FLASH_MAX_BYTES, fwcheck.UNO_RAM_MAX_BYTES
    print(f"uno/{name}: flash {s.flash} / {flash_max} bytes, static RAM {s.ram} / {ram_max} bytes")
    assert fwcheck.budget_violations(s, flash_max, ram_max) == []


def test_sizes_agree_with_avr_size() -> None:
    path = fwcheck.elf_path("uno")
    out = subprocess.run(["avr-size", "-A", str(path)], capture_output=True, text=True, check=True)
    section = {m[1]: int(m[2]) for m in re.finditer(r"^(\.\w+)\s+(\d+)\s+\d+", out.stdout, re.M)}
    s = fwcheck.sizes(fwcheck.read_elf(path))
    assert s.flash == section[".text"] + section[".data"]
    assert s.ram == section[".data"] + section[".bss"] + section.get(".noinit", 0)


def test_broken_budget_is_caught() -> None:
    s = fwcheck.sizes(fwcheck.read_elf(fwcheck.elf_path("uno")))
    assert fwcheck.budget_violations(s, s.flash, s.ram) == []
    broken = fwcheck.budget_violations(s, s.flash - 1, s.ram - 1)
    assert len(broken) == 2 and "flash" in broken[0] and "RAM" in broken[1]


# ---- platformio.ini ---------------------------------------------------------------


def pio_envs() -> dict[str, dict[str, object]]:
    if not PIO.exists():
        pytest.fail(f"{PIO} missing: run make setup-venv")
    out = subprocess.run(
        [str(PIO), "project", "config", "--json-output"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return {
        name[len("env:") :]: dict(items)
        for name, items in json.loads(out.stdout)
        if name.startswith("env:")
    }


def test_platformio_ini_envs() -> None:
    envs = pio_envs()
    assert set(envs) >= {"uno", "megaatmega2560", "native"}
    for name, board in (("uno", "uno"), ("megaatmega2560", "megaatmega2560")):
        env = envs[name]
        assert env["platform"] == "atmelavr"
        assert env["board"] == board
        assert env["framework"] == ["arduino"]
        assert env["monitor_speed"] == 115200
    als = envs["uno_als"]
    assert als["board"] == "uno" and als["platform"] == "atmelavr"
    assert {"-DIFIT_ALS=1", "-DIFIT_MOTIONCAL=0"} <= set(_flags(als))
    native = envs["native"]
    assert native["platform"] == "native"
    assert native["test_framework"] == "googletest"
    assert "framework" not in native


def _flags(env: dict[str, object]) -> list[str]:
    """An env's build_flags as single words (`--param X` stays one)."""
    words = " ".join(str(f) for f in env.get("build_flags", [])).split()
    out: list[str] = []
    for w in words:
        if out and out[-1] == "--param":
            out[-1] += " " + w
        else:
            out.append(w)
    return out


def test_platformio_builds_with_the_offline_builds_size_flags() -> None:
    """One source of truth for the flags that decide whether the Uno image fits."""
    text = (ROOT / "mk" / "avr.mk").read_text(encoding="utf-8")
    start = text.index("AVR_OPT ?=") + len("AVR_OPT ?=")
    line = text[start : text.index("\navr_common_flags", start)].replace("\\\n", " ")
    wanted = [*_flags({"build_flags": [line]}), "-DIFIT_AFTER_FP_SECTION=1"]
    for name in ("uno", "uno_als", "megaatmega2560"):
        assert set(wanted) <= set(_flags(pio_envs()[name])), name
