"""Label values and colours shared by every stage: 0 unknown, 1 drivable, 2 obstacle, 3 out of
range, in the colours of the thesis' GUI (Fig. 4.5)."""

from __future__ import annotations

from enum import IntEnum


class Label(IntEnum):
    UNKNOWN = 0  # too few points, not seen
    DRIVABLE = 1
    OBSTACLE = 2
    OUT_OF_RANGE = 3


# The thesis' GUI colours (Fig. 4.5), RGB 0-255.
LABEL_COLOURS: dict[Label, tuple[int, int, int]] = {
    Label.UNKNOWN: (40, 80, 230),
    Label.DRIVABLE: (30, 180, 60),
    Label.OBSTACLE: (220, 30, 30),
    Label.OUT_OF_RANGE: (0, 0, 0),
}
