"""Pictures that show a person what was decided and why (thesis Figs. 4.5-4.8, 4.12).

``classes.png``: top view of cells and readings in the thesis' colours, with a scale bar,
the sensor and its heading, and a legend. ``features.png``: the feature layers as grey
images (height variance, PCA unevenness with the adaptive regions outlined, slope, point
count). ``depth.png``: the depth-image chain of Fig. 4.8. ``side.png``: a side view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._picture_kernel import paint_points_kernel
from .labels import LABEL_COLOURS, Label

_MARGIN = 60
# zlib level of the pictures drawn from arrays: encoding is most of their time, and level 1
# writes them in about half of level 6's (the default) for files half again as large
FAST_PNG = 1


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def label_rgb(labels: np.ndarray) -> np.ndarray:
    rgb = np.zeros(labels.shape + (3,), np.uint8)
    for lab, colour in LABEL_COLOURS.items():
        rgb[labels == lab] = colour
    return rgb


def classes_layout(shape: tuple[int, int]) -> dict:
    """Pixel layout of ``classes.png``: the map panel is an exact raster, ``px`` pixels per
    cell, its lower-left corner at (``left``, ``bottom``) pixels from the image's bottom-left."""
    h, w = shape
    px = int(np.clip(np.ceil(800 / max(h, w)), 2, 12))  # about 800 pixels across
    return {
        "px": px,
        "left": _MARGIN,
        "bottom": _MARGIN,
        "width": w * px + 2 * _MARGIN + 160,
        "height": h * px + 2 * _MARGIN,
    }


def cell_pixel(shape: tuple[int, int], row: int, col: int) -> tuple[int, int]:
    """(x, y) pixel of cell (row, col)'s centre in ``classes.png``, y counted from the top."""
    lay = classes_layout(shape)
    x = lay["left"] + int((col + 0.5) * lay["px"])
    y = lay["height"] - (lay["bottom"] + int((row + 0.5) * lay["px"]))
    return x, y


def write_classes_png(
    path,
    labels: np.ndarray,
    origin,
    resolution: float,
    *,
    points: np.ndarray | None = None,
    point_labels: np.ndarray | None = None,
    sensor_xy=(0.0, 0.0),
    heading: float = 0.0,
    title: str = "",
) -> Path:
    """Top view of cell labels (and readings on top, darker) in the thesis' colours, drawn
    straight from the arrays (Pillow): the map an exact raster of ``px`` pixels a cell (see
    :func:`classes_layout`), a scale bar, the sensor and its heading, a legend."""
    from PIL import Image, ImageDraw

    h, w = labels.shape
    lay = classes_layout(labels.shape)
    px, left, bottom = lay["px"], lay["left"], lay["bottom"]
    img = Image.new("RGB", (lay["width"], lay["height"]), "white")
    raster = np.repeat(np.repeat(label_rgb(labels)[::-1], px, axis=0), px, axis=1)
    top = lay["height"] - bottom - h * px
    canvas = np.asarray(img).copy()
    canvas[top : top + h * px, left : left + w * px] = raster

    def to_pixel(x, y):
        u = left + (np.asarray(x) - origin[0]) / resolution * px
        v = lay["height"] - bottom - (np.asarray(y) - origin[1]) / resolution * px
        return u, v

    if points is not None and point_labels is not None and len(points):
        # each reading darker than its cell, in order, painted in one compiled pass
        shades = (label_rgb(np.arange(256, dtype=np.uint8)) * 0.6).astype(np.uint8)
        paint_points_kernel(
            np.ascontiguousarray(points, np.float64),
            np.ascontiguousarray(point_labels, np.uint8),
            shades,
            canvas,
            float(origin[0]),
            float(origin[1]),
            float(resolution),
            float(px),
            int(left),
            int(top),
            int(lay["height"] - bottom),
            int(w * px),
            int(h * px),
        )
    img = Image.fromarray(canvas)
    draw = ImageDraw.Draw(img)
    span = w * resolution
    bar = 10 ** np.floor(np.log10(span / 4))
    x0, y0 = left + 8, lay["height"] - bottom - 12
    draw.rectangle([x0, y0, x0 + bar / resolution * px, y0 + 3], fill="white")
    draw.text((x0, y0 - 14), f"{bar:g} m", fill="white")
    su, sv = to_pixel(sensor_xy[0], sensor_xy[1])
    arrow = max(span / 15 / resolution * px, 12)
    tip = (su + arrow * np.cos(heading), sv - arrow * np.sin(heading))
    draw.line([(su, sv), tip], fill="yellow", width=2)
    for side in (0.5, -0.5):  # the arrow's head, pointing along the heading
        back = (tip[0] - 8 * np.cos(heading + side), tip[1] + 8 * np.sin(heading + side))
        draw.line([tip, back], fill="yellow", width=2)
    draw.polygon([(su, sv - 7), (su - 6, sv + 5), (su + 6, sv + 5)], fill="yellow", outline="black")
    lx = left + w * px + 20
    for k, lab in enumerate(Label):
        y = 20 + 18 * k
        draw.rectangle([lx, y, lx + 22, y + 10], fill=tuple(LABEL_COLOURS[lab]))
        draw.text((lx + 28, y - 1), lab.name.lower().replace("_", " "), fill="black")
    if title:
        draw.text((8, 8), title, fill="black")
    img.save(path, format="PNG", compress_level=FAST_PNG)
    return Path(path)


def _region_edges(region: np.ndarray) -> np.ndarray:
    edge = np.zeros(region.shape, bool)
    edge[:, 1:] |= region[:, 1:] != region[:, :-1]
    edge[1:, :] |= region[1:, :] != region[:-1, :]
    return edge


def _draw_cost(ax, cost: np.ndarray, extent):
    """The cost grid on ``ax``: 0-99 on one colour scale (viridis), 100 black, -1 grey."""
    from matplotlib import colormaps

    graded = (cost >= 0) & (cost < 100)
    rgb = np.empty(cost.shape + (3,))
    rgb[...] = 0.85  # unknown
    rgb[cost >= 100] = 0.0  # lethal
    rgb[graded] = colormaps["viridis"](cost[graded] / 99.0)[:, :3]
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")
    # the colour bar for the graded part: a scale alone, no second image drawn
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    return ScalarMappable(norm=Normalize(0, 99), cmap="viridis")


def write_features_png(path, layers: dict, origin, resolution: float, title: str = "") -> Path:
    """Feature layers as grey images, bright = high (Figs. 4.5, 4.6), and the graded cost:
    one colour scale for 0-99, lethal (100) black, unknown light grey."""
    plt = _mpl()
    names = [
        ("height_variance", "height variance V_H (m^2)"),
        ("unevenness", "PCA unevenness u (m^2), regions outlined"),
        ("slope_deg", "PCA slope delta (deg)"),
        ("count", "points per cell"),
        ("cost", "cost: 0-99 graded, lethal black, unknown grey"),
    ]
    names = [(k, t) for k, t in names if k in layers]
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.4), squeeze=False)
    h, w = next(iter(layers.values())).shape
    extent = [origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution]
    for ax, (key, label) in zip(axes[0], names):
        img = np.asarray(layers[key], float)
        if key == "cost":
            shown = _draw_cost(ax, img, extent)
            ax.set_title(label, fontsize=9)
            ax.set_xlabel("x (m)")
            fig.colorbar(shown, ax=ax, fraction=0.046)
            continue
        finite = img[np.isfinite(img)]
        vmax = np.percentile(finite, 98) if finite.size else 1.0
        shown = ax.imshow(
            np.where(np.isfinite(img), img, 0),
            origin="lower",
            cmap="gray",
            vmin=0,
            vmax=vmax if vmax > 0 else 1,
            extent=extent,
            interpolation="nearest",
        )
        if key == "unevenness" and "pca_region" in layers:
            edges = _region_edges(layers["pca_region"])
            overlay = np.zeros((h, w, 4))
            overlay[edges] = (0.2, 0.6, 1.0, 0.8)
            ax.imshow(overlay, origin="lower", extent=extent, interpolation="nearest")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.colorbar(shown, ax=ax, fraction=0.046)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


DEPTH_PNG_MAX_SIDE = 4000  # pixels of a depth panel's width or height; more is decimated


def _blocks(img: np.ndarray, kr: int, kc: int, reduce) -> np.ndarray:
    """``img`` in blocks of ``kr`` x ``kc`` (the last ones padded), each to one value."""
    if kr == 1 and kc == 1:
        return img
    s, b = img.shape
    padded = np.zeros((-(-s // kr) * kr, -(-b // kc) * kc), img.dtype)
    padded[:s, :b] = img
    return reduce(padded.reshape(padded.shape[0] // kr, kr, padded.shape[1] // kc, kc), (1, 3))


def write_depth_png(
    path, chain, marks: np.ndarray, look: np.ndarray | None = None, title: str = ""
) -> Path:
    """The depth-image chain of Fig. 4.8, drawn straight from the arrays (Pillow): the depth
    image, Sobel G_x, the second difference, and the result with the marked readings (red);
    blue lines bound the beams that look forward and down. An image over
    ``DEPTH_PNG_MAX_SIDE`` scans or beams is drawn in blocks (a block marked where any of
    its readings is, edges by their largest value): 1 scan of 5,000,000 beams drew 24 GB."""
    from matplotlib import colormaps
    from PIL import Image, ImageDraw

    s0, b0 = chain.filtered.shape
    kr, kc = -(-s0 // DEPTH_PNG_MAX_SIDE), -(-b0 // DEPTH_PNG_MAX_SIDE)

    def magnitude(img):
        return np.nan_to_num(np.abs(np.asarray(img, np.float64)), nan=0.0, posinf=0.0)

    depth = np.asarray(np.asarray(chain.filtered)[::kr, ::kc], np.float64)  # one of a block
    sobel = _blocks(magnitude(chain.sobel), kr, kc, np.max)
    second = _blocks(magnitude(chain.second), kr, kc, np.max)
    marks = _blocks(np.asarray(marks, bool), kr, kc, np.any)
    if look is not None:
        look = _blocks(np.asarray(look, bool), kr, kc, np.any)
    s, b = depth.shape
    scale = max(1, int(np.ceil(160 / s)))  # rows are scans: at least 160 pixels a panel
    gap = 18

    def scaled(img, cmap, q):
        img = np.abs(np.asarray(img, np.float64))
        finite = img[np.isfinite(img)]
        vmax = np.percentile(finite, q) if finite.size else 1.0
        norm = np.clip(np.nan_to_num(img) / (vmax or 1.0), 0.0, 1.0)
        rgb = (colormaps[cmap](norm)[..., :3] * 255).astype(np.uint8)
        return np.repeat(rgb, scale, axis=0)

    result = scaled(depth, "gray", 100)
    rows, cols = np.nonzero(marks)
    for dr in range(scale):  # two pixels wide: one beam is too thin to see
        result[rows * scale + dr, cols] = (220, 30, 30)
        result[rows * scale + dr, np.minimum(cols + 1, b - 1)] = (220, 30, 30)
    panels = [
        (scaled(depth, "viridis", 99), "depth image (m)"),
        (scaled(sobel, "gray", 99), "|Sobel G_x|"),
        (scaled(second, "gray", 99), "|symmetric difference of G_x|"),
        (
            result,
            "result: readings marked obstacle (red); blue lines bound the beams that "
            "look forward and down",
        ),
    ]
    if kr > 1 or kc > 1:
        title = f"{title}  (drawn in blocks of {kr} x {kc} readings)".strip()
    height = 24 + len(panels) * (s * scale + gap)
    img = Image.new("RGB", (b + 20, height), "white")
    draw = ImageDraw.Draw(img)
    if title:
        draw.text((10, 4), title, fill="black")
    y = 24
    for panel, label in panels:
        draw.text((10, y), label, fill="black")
        img.paste(Image.fromarray(panel), (10, y + gap - 4))
        if look is not None:
            for r in np.flatnonzero(look.any(axis=1)):
                idx = np.flatnonzero(look[r])
                for c in (idx[0], idx[-1]):
                    draw.line(
                        [
                            (10 + c, y + gap - 4 + r * scale),
                            (10 + c, y + gap - 4 + (r + 1) * scale - 1),
                        ],
                        fill=(0, 160, 255),
                    )
        y += s * scale + gap
    img.save(path, format="PNG", compress_level=FAST_PNG)
    return Path(path)


def write_side_png(
    path, points: np.ndarray, point_labels: np.ndarray, *, max_range: float, title: str = ""
) -> Path:
    """Side view (x against z) of the readings in front of the sensor, in label colours."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    # the readings in front, at most about 80,000 of them evenly by order: counted, then
    # picked, a million at a time (no index array of all the readings in front)
    chunk = 1 << 20

    def in_front(lo):
        part = points[lo : lo + chunk]
        return np.flatnonzero((part[:, 0] > 0) & (np.hypot(part[:, 0], part[:, 1]) <= max_range))

    starts = range(0, len(points), chunk)
    total = sum(in_front(lo).size for lo in starts)
    step = total // 80000 + 1 if total > 80000 else 1
    picked, seen = [np.zeros(0, np.int64)], 0
    for lo in starts:
        front = in_front(lo)
        picked.append(lo + front[(seen + np.arange(front.size)) % step == 0])
        seen += front.size
    idx = np.concatenate(picked)
    ax.scatter(
        points[idx, 0], points[idx, 2], s=0.5, c=label_rgb(point_labels[idx]) / 255, linewidths=0
    )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title or "side view", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
