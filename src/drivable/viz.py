"""Pictures that show a person what was decided and why (thesis Figs. 4.5-4.8, 4.12).

``classes.png``: top view of cells and readings in the thesis' colours, with a scale bar,
the sensor and its heading, and a legend. ``features.png``: the feature layers as grey
images (height variance, PCA unevenness with the adaptive regions outlined, slope, point
count). ``depth.png``: the depth-image chain of Fig. 4.8. ``side.png``: a side view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .labels import LABEL_COLOURS, Label

_MARGIN = 60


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
    """Top view of cell labels (and readings on top, small) in the thesis' colours."""
    plt = _mpl()
    from matplotlib.patches import Patch
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    h, w = labels.shape
    lay = classes_layout(labels.shape)
    dpi = 100
    fig = plt.figure(figsize=(lay["width"] / dpi, lay["height"] / dpi), dpi=dpi)
    ax = fig.add_axes(
        [
            lay["left"] / lay["width"],
            lay["bottom"] / lay["height"],
            w * lay["px"] / lay["width"],
            h * lay["px"] / lay["height"],
        ]
    )
    x0, y0 = origin
    extent = [x0, x0 + w * resolution, y0, y0 + h * resolution]
    ax.imshow(label_rgb(labels), origin="lower", extent=extent, interpolation="nearest", alpha=1.0)
    if points is not None and point_labels is not None and len(points):
        inside = (
            (points[:, 0] >= extent[0])
            & (points[:, 0] <= extent[1])
            & (points[:, 1] >= extent[2])
            & (points[:, 1] <= extent[3])
        )
        sel = np.flatnonzero(inside)
        if sel.size > 60000:
            sel = sel[:: sel.size // 60000 + 1]
        cols = label_rgb(point_labels[sel]) / 255.0
        ax.scatter(points[sel, 0], points[sel, 1], s=0.4, c=cols * 0.6, linewidths=0)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xticks([])
    ax.set_yticks([])
    span = w * resolution
    bar = 10 ** np.floor(np.log10(span / 4))
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            bar,
            f"{bar:g} m",
            "lower left",
            pad=0.4,
            color="white",
            frameon=False,
            size_vertical=span / 200,
        )
    )
    arrow = span / 15
    ax.plot(
        sensor_xy[0],
        sensor_xy[1],
        marker="^",
        color="yellow",
        markersize=8,
        markeredgecolor="black",
    )
    ax.annotate(
        "",
        xy=(sensor_xy[0] + arrow * np.cos(heading), sensor_xy[1] + arrow * np.sin(heading)),
        xytext=(sensor_xy[0], sensor_xy[1]),
        arrowprops=dict(arrowstyle="->", color="yellow", lw=1.5),
    )
    handles = [
        Patch(color=np.array(LABEL_COLOURS[lab]) / 255, label=lab.name.lower().replace("_", " "))
        for lab in Label
    ]
    fig.legend(handles=handles, loc="upper right", frameon=False, fontsize=8)
    if title:
        fig.text(0.01, 0.98, title, va="top", fontsize=9)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def _region_edges(region: np.ndarray) -> np.ndarray:
    edge = np.zeros(region.shape, bool)
    edge[:, 1:] |= region[:, 1:] != region[:, :-1]
    edge[1:, :] |= region[1:, :] != region[:-1, :]
    return edge


def write_features_png(path, layers: dict, origin, resolution: float, title: str = "") -> Path:
    """Feature layers as grey images, bright = high (Figs. 4.5, 4.6)."""
    plt = _mpl()
    names = [
        ("height_variance", "height variance V_H (m^2)"),
        ("unevenness", "PCA unevenness u (m^2), regions outlined"),
        ("slope_deg", "PCA slope delta (deg)"),
        ("count", "points per cell"),
    ]
    names = [(k, t) for k, t in names if k in layers]
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.4), squeeze=False)
    h, w = next(iter(layers.values())).shape
    extent = [origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution]
    for ax, (key, label) in zip(axes[0], names):
        img = np.asarray(layers[key], float)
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


def write_depth_png(
    path, chain, marks: np.ndarray, look: np.ndarray | None = None, title: str = ""
) -> Path:
    """The depth-image chain of Fig. 4.8: depth image, Sobel G_x, second difference, and
    the result with the marked readings."""
    plt = _mpl()
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    panels = [
        (chain.filtered, "depth image (m)", "viridis"),
        (np.abs(chain.sobel), "|Sobel G_x|", "gray"),
        (np.abs(chain.second), "|symmetric difference of G_x|", "gray"),
    ]
    for ax, (img, label, cmap) in zip(axes, panels):
        finite = img[np.isfinite(img)]
        vmax = np.percentile(finite, 99) if finite.size else 1
        ax.imshow(img, aspect="auto", cmap=cmap, vmin=0, vmax=vmax or 1, interpolation="nearest")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("scan")
    axes[3].imshow(chain.filtered, aspect="auto", cmap="gray", interpolation="nearest")
    s, b = np.nonzero(marks)
    axes[3].scatter(b, s, s=3, c="red", linewidths=0)
    if look is not None:
        # the beams that count differ per scan; mark each row's first and last one
        rows = np.flatnonzero(look.any(axis=1))
        first = np.array([np.flatnonzero(look[r])[0] for r in rows])
        last = np.array([np.flatnonzero(look[r])[-1] for r in rows])
        for ax in axes:
            ax.plot(first, rows, color="deepskyblue", lw=1)
            ax.plot(last, rows, color="deepskyblue", lw=1)
    axes[3].set_title(
        "result: readings marked obstacle (red); blue lines bound the beams "
        "that look forward and down",
        fontsize=9,
    )
    axes[3].set_xlabel("beam")
    axes[3].set_ylabel("scan")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return Path(path)


def write_side_png(
    path, points: np.ndarray, point_labels: np.ndarray, *, max_range: float, title: str = ""
) -> Path:
    """Side view (x against z) of the readings in front of the sensor, in label colours."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    sel = (points[:, 0] > 0) & (np.hypot(points[:, 0], points[:, 1]) <= max_range)
    idx = np.flatnonzero(sel)
    if idx.size > 80000:
        idx = idx[:: idx.size // 80000 + 1]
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
