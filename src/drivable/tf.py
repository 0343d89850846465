"""Transforms between frames as ROS's tf gives them (REP 105: ``map`` -> ``odom`` ->
``base_link`` -> the sensor): each frame has one parent; static transforms hold for good,
dynamic ones are kept for the last ``keep_s`` seconds and interpolated between (linear for
the translation, slerp for the rotation).

A transform ``parent <- child`` maps a point given in ``child`` into ``parent``:
``p_parent = R p_child + t``, as tf's ``TransformStamped`` (header.frame_id = parent,
child_frame_id = child) means it.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from .trajectory import rotation_matrices, slerp


@dataclass(frozen=True)
class Transform:
    """``rotation [3, 3]`` and ``translation [3]``: ``p_parent = R p_child + t``."""

    rotation: np.ndarray
    translation: np.ndarray

    @classmethod
    def identity(cls) -> Transform:
        return cls(np.eye(3), np.zeros(3))

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def inverse(self) -> Transform:
        rt = self.rotation.T
        return Transform(rt, -rt @ self.translation)

    def apply(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, float) @ self.rotation.T + self.translation

    @property
    def yaw(self) -> float:
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))


class TransformBuffer:
    """The tf tree: :meth:`add` what ``/tf`` and ``/tf_static`` say, :meth:`lookup` a
    transform between any two connected frames at a time (None where the frames are not
    connected or a dynamic link has nothing near that time)."""

    def __init__(self, keep_s: float = 10.0):
        self.keep_s = keep_s
        self.parent: dict[str, str] = {}
        self.static: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # child -> (t, q)
        self.dynamic: dict[str, list[tuple[float, np.ndarray, np.ndarray]]] = {}

    def add(self, parent: str, child: str, stamp: float, translation, rotation, *, static=False):
        """``parent <- child`` at ``stamp`` (s): translation (x, y, z), rotation (x, y, z, w)."""
        from .types import MAX_COORDINATE

        parent, child = parent.lstrip("/"), child.lstrip("/")
        if not parent or not child or parent == child:
            return
        t, q = np.asarray(translation, float), np.asarray(rotation, float)
        if not (np.isfinite(t).all() and np.isfinite(q).all() and np.linalg.norm(q) > 1e-6):
            return  # what a peer sent that cannot place anything: not kept
        if np.abs(t).max() > MAX_COORDINATE or not np.isfinite(stamp):
            return
        self.parent[child] = parent
        if static:
            self.static[child] = (t, q)
            self.dynamic.pop(child, None)
            return
        history = self.dynamic.setdefault(child, [])
        k = bisect.bisect([h[0] for h in history], stamp)
        history.insert(k, (float(stamp), t, q))
        newest = history[-1][0]
        while history and history[0][0] < newest - self.keep_s:
            history.pop(0)

    def _link(self, child: str, stamp: float | None) -> Transform | None:
        if child in self.static:
            t, q = self.static[child]
            return Transform(rotation_matrices(q), t)
        history = self.dynamic.get(child)
        if not history:
            return None
        if stamp is None or stamp >= history[-1][0]:
            # at or after the newest: the newest, as tf answers "latest" (a small lag allowed)
            if stamp is not None and stamp - history[-1][0] > 0.5:
                return None
            _, t, q = history[-1]
            return Transform(rotation_matrices(q), t)
        if stamp < history[0][0]:
            return None
        k = bisect.bisect([h[0] for h in history], stamp)
        (t0, a, qa), (t1, b, qb) = history[k - 1], history[k]
        share = 0.0 if t1 <= t0 else (stamp - t0) / (t1 - t0)
        return Transform(rotation_matrices(slerp(qa, qb, share)), a + share * (b - a))

    def _to_root(self, frame: str) -> list[str]:
        chain, seen = [frame], {frame}
        while chain[-1] in self.parent:
            up = self.parent[chain[-1]]
            if up in seen:  # a cycle someone published: stop there
                break
            chain.append(up)
            seen.add(up)
        return chain

    def lookup(self, target: str, source: str, stamp: float | None = None) -> Transform | None:
        """``target <- source`` at ``stamp`` (None: the newest): maps points in ``source``
        into ``target``."""
        target, source = target.lstrip("/"), source.lstrip("/")
        if target == source:
            return Transform.identity()
        up_source, up_target = self._to_root(source), self._to_root(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            return None
        common_from_source = self._up_to(up_source, common, stamp)
        common_from_target = self._up_to(up_target, common, stamp)
        if common_from_source is None or common_from_target is None:
            return None
        return common_from_target.inverse() @ common_from_source

    def _up_to(self, chain: list[str], ancestor: str, stamp) -> Transform | None:
        """``ancestor <- chain[0]`` through the links of ``chain`` (a frame and its parents)."""
        out = Transform.identity()
        for child in chain[: chain.index(ancestor)]:
            link = self._link(child, stamp)
            if link is None:
                return None
            out = link @ out
        return out
