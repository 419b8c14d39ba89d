"""Static RAM plus the deepest stack during calibrations stays within the
Uno's budget (fwstack.py runs the calibrations on the simulated board).

Checked on the Uno image. Skipped when the simulator is not built.
"""

from __future__ import annotations

from pathlib import Path

import fwcheck
import fwstack
import pytest

pytestmark = pytest.mark.skipif(
    not fwstack.SIM.exists(), reason=f"{fwstack.SIM} not built (make sim)"
)


def budget_image(name: str) -> Path:
    elf = fwcheck.elf_path("uno", name)
    if not elf.exists():
        pytest.skip(f"{elf.relative_to(fwcheck.ROOT)} not built (make test-firmware)")
    return elf


@pytest.mark.parametrize("name", fwcheck.BUDGET_IMAGES)
def test_static_ram_plus_deepest_stack_within_budget(tmp_path: Path, name: str) -> None:
    elf = budget_image(name)
    f = fwstack.measure(elf, tmp_path)
    budget = fwstack.UNO_RAM_PLUS_STACK_MAX_BYTES
    print(f"{elf.relative_to(fwcheck.ROOT)}: static {f.static_ram} + stack {f.max_stack}"
          f" = {f.total} bytes (budget {budget})")
    assert f.static_ram > 0 and f.max_stack > 0  # measured, not defaulted
    assert f.total <= budget, (
        f"{elf.relative_to(fwcheck.ROOT)}: static RAM {f.static_ram} + deepest stack"
        f" {f.max_stack} = {f.total} bytes > {budget}"
    )


def test_recording_covers_every_direction(tmp_path: Path) -> None:
    # The calibrations must reach the deepest solve: a full sphere of
    # directions, on an ellipsoid (so the full model has work to do).
    path = fwstack.recording(tmp_path / "r.csv")
    rows = [tuple(map(int, ln.split(",")[:3])) for ln in path.read_text().splitlines()[1:]]
    assert len(rows) >= fwstack.SAMPLES
    for axis in range(3):
        values = [r[axis] for r in rows]
        assert min(values) < -3000 and max(values) > 3000
