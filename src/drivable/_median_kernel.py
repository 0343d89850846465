"""Compiled medians of a depth image (numba, cached on disk), with scipy.ndimage's
``mode="nearest"`` edges: the 3 x 3 prefilter (thesis 3.4.1 step 1; over the valid readings
only by default, or with error codes taking part as 0) and the horizontal 3 x 1 median of
the edge chain (thesis 3.4.3). ``ndimage.median_filter``'s values where all take part, and
a numpy reference's over the valid ones: the tests compare them."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _sort3(a, b, c):  # pragma: no cover - compiled
    lo, hi = min(a, b), max(a, b)
    return min(lo, c), max(lo, min(hi, c)), max(hi, c)


@njit(cache=True, nogil=True)
def median_3x3_kernel(image):  # pragma: no cover - compiled
    """The median of each 3 x 3 window: each column of three sorted once, then the median of
    (the largest of the lows, the median of the middles, the smallest of the highs), which
    is the median of the nine."""
    s, b = image.shape
    out = np.empty_like(image)
    lows = np.empty(b, image.dtype)
    mids = np.empty(b, image.dtype)
    highs = np.empty(b, image.dtype)
    for r in range(s):
        up, down = max(r - 1, 0), min(r + 1, s - 1)
        for c in range(b):
            lows[c], mids[c], highs[c] = _sort3(image[up, c], image[r, c], image[down, c])
        for c in range(b):
            left, right = max(c - 1, 0), min(c + 1, b - 1)
            lo = max(lows[left], max(lows[c], lows[right]))
            hi = min(highs[left], min(highs[c], highs[right]))
            mid = _sort3(mids[left], mids[c], mids[right])[1]
            out[r, c] = _sort3(lo, mid, hi)[1]
    return out


@njit(cache=True, nogil=True)
def median_3x1_kernel(image, valid):  # pragma: no cover - compiled
    """The horizontal median where all three readings are valid; the reading elsewhere."""
    s, b = image.shape
    out = image.copy()
    for r in range(s):
        for c in range(b):
            lo, hi = max(c - 1, 0), min(c + 1, b - 1)
            if not (valid[r, lo] and valid[r, c] and valid[r, hi]):
                continue
            x, y, z = image[r, lo], image[r, c], image[r, hi]
            out[r, c] = max(min(x, y), min(max(x, y), z))
    return out


@njit(cache=True, nogil=True)
def prefilter_valid_kernel(ranges, lo, hi):  # pragma: no cover - compiled
    """Thesis 3.4.1 step 1 over the valid readings only (finite, above ``lo``, at most
    ``hi``): each valid reading becomes the median of the valid ones of its 3 x 3 window
    (``mode="nearest"`` edges), of an even count the middle one nearer the reading itself;
    a reading with fewer than 5 valid in its window (most of it no echo) becomes invalid,
    as the median with error codes taking part makes it; invalid ones stay invalid (NaN)."""
    s, b = ranges.shape
    out = np.empty((s, b), np.float32)
    win = np.empty(9, np.float32)
    for r in range(s):
        for c in range(b):
            v = ranges[r, c]
            if not (np.isfinite(v) and v > lo and v <= hi):
                out[r, c] = np.nan
                continue
            n = 0
            for dr in range(-1, 2):
                rr = min(max(r + dr, 0), s - 1)
                for dc in range(-1, 2):
                    cc = min(max(c + dc, 0), b - 1)
                    w = ranges[rr, cc]
                    if np.isfinite(w) and w > lo and w <= hi:
                        k = n  # insertion into the sorted window
                        while k > 0 and win[k - 1] > w:
                            win[k] = win[k - 1]
                            k -= 1
                        win[k] = w
                        n += 1
            if n < 5:
                out[r, c] = np.nan
                continue
            low, high = win[(n - 1) // 2], win[n // 2]
            out[r, c] = low if abs(low - v) <= abs(high - v) else high
    return out


@njit(cache=True, nogil=True)
def prefilter_kernel(ranges, lo, hi):  # pragma: no cover - compiled
    """Thesis 3.4.1 step 1 in one pass: the 3 x 3 median of the readings, where an invalid
    one (NaN, +-inf, <= ``lo`` or > ``hi``) takes part as 0 (an error code is the small value
    it is); invalid readings stay invalid (NaN)."""
    s, b = ranges.shape
    raw = np.empty((s, b), np.float32)
    valid = np.empty((s, b), np.bool_)
    for r in range(s):
        for c in range(b):
            v = ranges[r, c]
            ok = np.isfinite(v) and v > lo and v <= hi
            valid[r, c] = ok
            raw[r, c] = v if ok else np.float32(0.0)
    med = median_3x3_kernel(raw)
    for r in range(s):
        for c in range(b):
            if not valid[r, c]:
                med[r, c] = np.nan
    return med
