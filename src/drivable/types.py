"""Core data types shared by every stage: the point cloud (:class:`Cloud`). The sweep, the
other input type, lives with its kinematics in :mod:`drivable.sweep`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the largest coordinate a cloud, a pose or the sensor may have: half the Earth's
# circumference, so that georeferenced clouds fit (UTM northings up to 1e7 m, ECEF up to
# 6.4e6 m); beyond, float32 pictures keep no metres and grids overflow
MAX_COORDINATE = 2e7


def coordinate_faults(points: np.ndarray) -> tuple[int, int, tuple[int, float] | None]:
    """Of ``points [N, 3]``: how many rows hold a NaN or infinite coordinate, the first of
    them (-1: none), and the index and value of the first coordinate beyond
    :data:`MAX_COORDINATE` metres in a finite row (None: none). The usual case (all within)
    takes one vectorised pass; a second finds the faults (no N x 3 mask)."""
    from ._coordinates_kernel import all_within_kernel, coordinate_faults_kernel

    pts = np.ascontiguousarray(points, np.float64)
    if not len(pts):
        return 0, -1, None
    if all_within_kernel(pts.reshape(-1), float(MAX_COORDINATE)):
        return 0, -1, None  # the usual case, without the point-by-point pass
    n_bad, first_bad, row = coordinate_faults_kernel(pts, float(MAX_COORDINATE))
    if row < 0:
        return int(n_bad), int(first_bad), None
    value = pts[row]
    return int(n_bad), int(first_bad), (int(row), float(value[np.argmax(np.abs(value))]))


@dataclass(frozen=True, eq=False)
class Cloud:
    """3-D points with, for a sweep, the reading each point came from.

    Attributes
    ----------
    points : ``[N, 3]`` float64, metres.
    index : ``[N]`` int64, the row-major reading index ``s * B + b`` in the source sweep; None
        for a plain cloud, whose points are its readings in order (no 8 B a point spent on
        ``arange(N)``).
    n_readings : readings of the source, so that per-point labels can be scattered back to
        one label per reading.
    ring, intensity : optional ``[N]`` per-point fields.
    image_shape : ``(S, B)`` of the source sweep, where there is one.
    source : the file (or input) the cloud came from, for messages.
    """

    points: np.ndarray
    index: np.ndarray | None
    n_readings: int
    ring: np.ndarray | None = None
    intensity: np.ndarray | None = None
    image_shape: tuple[int, int] | None = None
    source: str = "input"

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def per_reading(self, values: np.ndarray, fill=0) -> np.ndarray:
        """Scatter one value per point back to one value per reading (``fill`` elsewhere)."""
        if self.index is None:
            return np.asarray(values)
        out = np.full(self.n_readings, fill, dtype=np.asarray(values).dtype)
        out[self.index] = values
        return out

    def per_point(self, values: np.ndarray) -> np.ndarray:
        """One value per reading (``per_reading``'s output) back to one per point."""
        return np.asarray(values) if self.index is None else np.asarray(values)[self.index]

    def __repr__(self) -> str:
        return f"Cloud({len(self)} points of {self.n_readings} readings)"
