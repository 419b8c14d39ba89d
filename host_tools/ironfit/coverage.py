"""Direction bins: which directions calibrated samples point to (docs/MODELS.md).

72 equal-area bins: 6 latitude bands of equal height in z/|h| times 12
azimuth sectors of 30 degrees; bin = 12 * band + sector.
"""

from __future__ import annotations

import numpy as np

BANDS = 6
SECTORS = 12
BINS = BANDS * SECTORS
NO_BIN = 0xFF  # a zero vector has no direction
# The board refuses a sensor collection's fit whose running coverage is below this
# (IFIT_DEV_COV_MIN, lib/ironfit/src/ifit_device.h; docs/MODELS.md).
BOARD_COVERAGE_MIN = 0.5


def sectors(h: np.ndarray) -> np.ndarray:
    """Azimuth sector 0..11 of each row of h (n x 2 or n x 3): 30 degrees each from +x."""
    x, y = h[:, 0], h[:, 1]
    angle_deg = np.degrees(np.arctan2(y, x))
    angle_deg = np.where(angle_deg < 0.0, angle_deg + 360.0, angle_deg)
    # x = y = 0 is sector 0 by definition (atan2(-0, -0) would say 180 degrees).
    angle_deg = np.where((x == 0.0) & (y == 0.0), 0.0, angle_deg)
    # A tiny negative angle + 360 can round to 360.0: that is still sector 11.
    return np.minimum((angle_deg // 30.0).astype(np.int64), SECTORS - 1)


def bins(h: np.ndarray) -> np.ndarray:
    """Bin 0..71 of each row of h (n x 3); NO_BIN for a zero vector."""
    h = np.asarray(h, dtype=float).reshape(-1, 3)
    norm = np.sqrt(np.einsum("ij,ij->i", h, h))
    zero = norm == 0.0
    t = np.divide(h[:, 2], norm, out=np.zeros(len(h)), where=~zero)
    band = np.clip(np.floor((t + 1.0) * 3.0).astype(np.int64), 0, BANDS - 1)
    out = band * SECTORS + sectors(h)
    return np.where(zero, NO_BIN, out)


def coverage_fraction(h: np.ndarray, planar: bool = False) -> float:
    """Fraction of the 72 bins (planar: of the 12 sectors) that hold a sample of h."""
    hit = bins(h)
    seen = np.bincount(hit[hit != NO_BIN], minlength=BINS) > 0
    if planar:
        # The sectors of the 3-D bins hit, as the core counts them.
        return int(np.count_nonzero(seen.reshape(BANDS, SECTORS).any(axis=0))) / SECTORS
    return int(np.count_nonzero(seen)) / BINS
