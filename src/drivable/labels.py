"""Label values and colours shared by every stage: 0 unknown, 1 drivable, 2 obstacle, 3 out of
range, in the colours of the thesis' GUI (Fig. 4.5)."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Label(IntEnum):
    UNKNOWN = 0  # too few points, not seen
    DRIVABLE = 1
    OBSTACLE = 2
    OUT_OF_RANGE = 3


class Code:
    """Each :class:`Label` as a numpy ``uint8``: what the compiled kernels take, and what
    the per-scan passes compare arrays with (numpy compares an array with an ``IntEnum``
    member by a slow path: 8.5 us against 1.8 us on a 16 x 16 grid here)."""

    UNKNOWN = np.uint8(Label.UNKNOWN)
    DRIVABLE = np.uint8(Label.DRIVABLE)
    OBSTACLE = np.uint8(Label.OBSTACLE)
    OUT_OF_RANGE = np.uint8(Label.OUT_OF_RANGE)


# The thesis' GUI colours (Fig. 4.5), RGB 0-255.
LABEL_COLOURS: dict[Label, tuple[int, int, int]] = {
    Label.UNKNOWN: (40, 80, 230),
    Label.DRIVABLE: (30, 180, 60),
    Label.OBSTACLE: (220, 30, 30),
    Label.OUT_OF_RANGE: (0, 0, 0),
}
