"""Checks of the built firmware: ELF sizes against the Uno budgets, Intel HEX
validity against the ELF's flash image, and the flash command line.

Used by test_firmware_build.py; run as a script it prints the size table:
    .venv/bin/python test/firmware/fwcheck.py
"""

from __future__ import annotations

import struct
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
F_CPU_HZ = 16_000_000  # both boards run at 16 MHz
BOARDS = ("uno", "mega")
# Images per board: the firmware as configured (include/board_config.h
# IFIT_I2C_BACKEND, the TWI adapter) and the check build on the Wire adapter.
FIRMWARE = "ironfit"
WIRE_FIRMWARE = "ironfit-wire"
VARIANTS = (FIRMWARE, WIRE_FIRMWARE)
# The Uno firmware with the noise-bias correction (IFIT_ALS, the Mega's default) in
# place of MotionCal mode (IFIT_MOTIONCAL 0), which makes room for it.
ALS_FIRMWARE = "ironfit-als"
IMAGES = (*((b, v) for b in BOARDS for v in VARIANTS), ("uno", ALS_FIRMWARE))
# The Uno images held to the Uno's budgets: the default, and the one with the
# noise-bias correction in place of MotionCal mode.
BUDGET_IMAGES = (FIRMWARE, ALS_FIRMWARE)

# Budgets for the Uno (ATmega328P): flash of 32 KB less the 0.5 KB optiboot
# leaves 31.5 KB; 28 KB keeps a margin. Static RAM (.data + .bss) at most
# 1300 of the 2048 bytes leaves about 750 bytes for the stack.
UNO_FLASH_MAX_BYTES = 28672
UNO_RAM_MAX_BYTES = 1300

# AVR ELF address spaces: data memory is mapped at 0x800000, EEPROM at 0x810000.
AVR_DATA_BASE = 0x800000


def elf_path(board: str, name: str = FIRMWARE) -> Path:
    return ROOT / "build" / "avr" / board / f"{name}.elf"


def hex_path(board: str, name: str = FIRMWARE) -> Path:
    return ROOT / "build" / "avr" / board / f"{name}.hex"


def firmware_elfs() -> list[Path]:
    """Every image that is built, boards and variants."""
    paths = [elf_path(b, v) for b, v in IMAGES]
    return [p for p in paths if p.exists()]


def board_of(elf: Path) -> str:
    return elf.parent.name


@dataclass(frozen=True)
class Section:
    name: str
    sh_type: int
    flags: int
    addr: int
    offset: int
    size: int


@dataclass(frozen=True)
class Segment:
    p_type: int
    offset: int
    vaddr: int
    paddr: int
    filesz: int


class ElfError(ValueError):
    pass


SHT_NOBITS = 8
SHF_ALLOC = 0x2
PT_LOAD = 1


class Elf32:
    """The few parts of a little-endian ELF32 file these checks need."""

    def __init__(self, data: bytes) -> None:
        if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
            raise ElfError("not a little-endian ELF32 file")
        self.data = data
        (phoff, shoff) = struct.unpack_from("<II", data, 0x1C)
        (phentsize, phnum, shentsize, shnum, shstrndx) = struct.unpack_from("<HHHHH", data, 0x2A)
        self.segments = [self._segment(phoff + i * phentsize) for i in range(phnum)]
        raw = [struct.unpack_from("<IIIIII", data, shoff + i * shentsize) for i in range(shnum)]
        strtab = raw[shstrndx]
        names = data[strtab[4] : strtab[4] + strtab[5]]
        self.sections = [
            Section(self._name(names, r[0]), r[1], r[2], r[3], r[4], r[5]) for r in raw
        ]

    def _segment(self, off: int) -> Segment:
        p_type, offset, vaddr, paddr, filesz = struct.unpack_from("<IIIII", self.data, off)
        return Segment(p_type, offset, vaddr, paddr, filesz)

    @staticmethod
    def _name(names: bytes, index: int) -> str:
        end = names.index(b"\0", index)
        return names[index:end].decode("ascii")

    def section_size(self, name: str) -> int:
        return sum(s.size for s in self.sections if s.name == name)

    def flash_image(self) -> dict[int, int]:
        """Byte address -> value of everything loaded into flash (program
        headers with contents at a flash load address)."""
        image: dict[int, int] = {}
        for seg in self.segments:
            if seg.p_type != PT_LOAD or seg.filesz == 0 or seg.paddr >= AVR_DATA_BASE:
                continue
            chunk = self.data[seg.offset : seg.offset + seg.filesz]
            for i, b in enumerate(chunk):
                image[seg.paddr + i] = b
        return image


def read_elf(path: Path) -> Elf32:
    return Elf32(path.read_bytes())


@dataclass(frozen=True)
class Sizes:
    flash: int  # bytes: .text + .data (initial values are stored in flash)
    ram: int  # bytes: .data + .bss + .noinit (static RAM, before the stack)


def sizes(elf: Elf32) -> Sizes:
    data = elf.section_size(".data")
    text = elf.section_size(".text")
    bss = elf.section_size(".bss") + elf.section_size(".noinit")
    return Sizes(flash=text + data, ram=data + bss)


def budget_violations(s: Sizes, flash_max: int, ram_max: int) -> list[str]:
    """Empty when within budget, else one message per broken budget."""
    out = []
    if s.flash > flash_max:
        out.append(f"flash {s.flash} bytes > budget {flash_max}")
    if s.ram > ram_max:
        out.append(f"static RAM {s.ram} bytes > budget {ram_max}")
    return out


class HexError(ValueError):
    pass


def parse_intel_hex(text: str) -> dict[int, int]:
    """Byte address -> value. Raises HexError on any malformed record, bad
    checksum, missing or early end-of-file record, or overlapping data."""
    image: dict[int, int] = {}
    base = 0
    lines = text.splitlines()
    seen_eof = False
    for n, line in enumerate(lines, 1):
        if seen_eof:
            raise HexError(f"line {n}: data after the end-of-file record")
        if not line.startswith(":"):
            raise HexError(f"line {n}: does not start with ':'")
        try:
            rec = bytes.fromhex(line[1:])
        except ValueError as e:
            raise HexError(f"line {n}: not hex digits") from e
        if len(rec) < 5 or len(rec) != rec[0] + 5:
            raise HexError(f"line {n}: byte count does not match the record length")
        if sum(rec) & 0xFF:
            raise HexError(f"line {n}: checksum mismatch")
        count, addr, rtype, payload = rec[0], (rec[1] << 8) | rec[2], rec[3], rec[4 : 4 + rec[0]]
        if rtype == 0x00:
            for i, b in enumerate(payload):
                a = base + addr + i
                if a in image:
                    raise HexError(f"line {n}: address 0x{a:x} written twice")
                image[a] = b
        elif rtype == 0x01:
            if count != 0:
                raise HexError(f"line {n}: end-of-file record with data")
            seen_eof = True
        elif rtype == 0x02 and count == 2:
            base = ((payload[0] << 8) | payload[1]) << 4
        elif rtype == 0x04 and count == 2:
            base = ((payload[0] << 8) | payload[1]) << 16
        elif rtype in (0x03, 0x05) and count == 4:
            pass  # start address: no data
        else:
            raise HexError(f"line {n}: unknown record type 0x{rtype:02x} or bad length")
    if not seen_eof:
        raise HexError("no end-of-file record")
    return image


def flash_command(board: str, port: str, name: str = FIRMWARE) -> list[str]:
    """The avrdude command `make flash` must run (the bootloaders' settings)."""
    settings = {"uno": ("m328p", "arduino", []), "mega": ("m2560", "wiring", ["-D"])}
    part, prog, extra = settings[board]
    hexfile = f"build/avr/{board}/{name}.hex"
    cmd = ["avrdude", "-p", part, "-c", prog, "-P", port, "-b", "115200", *extra]
    return [*cmd, "-U", f"flash:w:{hexfile}:i"]


def report() -> int:
    print("firmware sizes (bytes; flash = .text + .data, RAM = .data + .bss + .noinit)")
    print(f"{'image':<26} {'flash':>7} {'RAM':>6}  budget")
    status = 0
    for board, name in IMAGES:
        path = elf_path(board, name)
        label = f"{board}/{name}"
        if not path.exists():
            print(f"{label:<26} missing {path.relative_to(ROOT)} (make test-firmware builds it)")
            status |= 1 if name in BUDGET_IMAGES and board == "uno" else 0
            continue
        s = sizes(read_elf(path))
        if board == "uno" and name in BUDGET_IMAGES:
            broken = budget_violations(s, UNO_FLASH_MAX_BYTES, UNO_RAM_MAX_BYTES)
            note = f"flash <= {UNO_FLASH_MAX_BYTES}, RAM <= {UNO_RAM_MAX_BYTES}: "
            note += "; ".join(broken) if broken else "ok"
            status |= 1 if broken else 0
        else:
            note = "(no budget)"
        print(f"{label:<26} {s.flash:>7} {s.ram:>6}  {note}")
    return status


if __name__ == "__main__":
    sys.exit(report())
