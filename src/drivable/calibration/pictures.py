"""The calibration's pictures: the fitted line with its residuals (thesis Fig. 4.3) and the
slow sweep's stairs (Fig. 4.4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _save_atomic(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from ..io._atomic import atomic_file

    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)


def write_calibration_pictures(result: dict, directory: Path, stem: str) -> list[Path]:
    """``STEM_fit.png`` (PWM against angle with the line, or the up- and down-going lines,
    and the residuals on a scale where the inliers show, Fig. 4.3) and, where there was a
    slow sweep, ``STEM_stairs.png`` (Fig. 4.4: the stairs, outliers left out of the scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot = result["_plot"]
    m = result["ticks_per_degree"]
    paths = []
    fig, (ax, axr) = plt.subplots(
        2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    sel = plot["fit"]
    a, p, d = plot["angle_deg"][sel], plot["pwm"][sel], plot["direction"][sel]
    inl = plot["inlier"]
    lines = [("up", 1, "tab:blue"), ("down", -1, "tab:orange")]
    lines = [(n, k, c) for n, k, c in lines if result[n] is not None] or [("all", 1, "tab:blue")]
    # the scale of the used samples: rejected ones (a blocked view reads as 60-90 deg) are
    # drawn at the edge instead of squashing the line
    x_lo, x_hi = float(np.min(a[inl])) - 2.0, float(np.max(a[inl])) + 2.0
    y_lo, y_hi = float(np.min(p[inl])) - 40.0, float(np.max(p[inl])) + 40.0
    xs = np.linspace(x_lo + 2.0, x_hi - 2.0, 2)
    for name, k, colour in lines:
        mine = (d == k) if name != "all" else np.ones(d.size, bool)
        b = result[name]["offset_ticks"] if name != "all" else result["offset_ticks"]
        ax.plot(a[inl & mine], p[inl & mine], ".", ms=3, color=colour, label=f"{name} (used)")
        ax.plot(xs, m * xs + b, "-", color=colour, lw=1, label=f"p = {m:.3f} alpha + {b:.1f}")
    if (~inl).any():
        ax.plot(
            np.clip(a[~inl], x_lo, x_hi),
            np.clip(p[~inl], y_lo, y_hi),
            "x",
            color="red",
            label="rejected (at the edge where outside)",
        )
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_ylabel("PWM (ticks)")
    hyst = result.get("hysteresis_ticks")
    extra = f", hysteresis {hyst:.1f} ticks" if hyst is not None else ""
    ax.set_title(
        f"{result['axis']} servo calibration (thesis Fig. 4.3): "
        f"{result['residual_deg']:.3f} deg residual{extra}",
        fontsize=10,
    )
    ax.legend(fontsize=7)
    res = plot["residual_deg"]
    ok = res[inl]
    lim = 4 * max(float(np.max(np.abs(ok))) if ok.size else 0.1, 0.05)
    axr.plot(a[inl], res[inl], ".", ms=2, color="tab:blue")
    axr.plot(np.clip(a[~inl], x_lo, x_hi), np.clip(res[~inl], -lim, lim), "x", color="red", ms=4)
    axr.set_ylim(-lim, lim)
    axr.axhline(0, color="black", lw=0.8)
    axr.set_xlabel("angle (deg)")
    axr.set_ylabel("residual (deg)")
    axr.set_title("residuals of the used samples; rejected ones at the edge (red)", fontsize=8)
    fig.tight_layout()
    path = directory / f"{stem}_fit.png"
    _save_atomic(fig, path)
    paths.append(path)
    if plot["slow"].any():
        fig, ax = plt.subplots(figsize=(7, 3.5))
        slow = plot["slow"] & np.isfinite(plot["angle_deg"])
        # a window of 120 ticks, as Fig. 4.4: over the whole range the stairs are too fine
        centre = float(np.median(plot["pwm"][slow])) if slow.any() else 0.0
        slow &= np.abs(plot["pwm"] - centre) <= 60
        ps, ang, dirs = plot["pwm"][slow], plot["angle_deg"][slow], plot["direction"][slow]
        # the scale of the stairs: where the commanded line runs, not where outliers lie
        cmd = (ps - result["offset_ticks"]) / m
        near = np.abs(ang - cmd) < 1.0
        for k, colour, name in ((1, "tab:blue", "going up"), (-1, "tab:orange", "going down")):
            mine = (dirs == k) & near
            if mine.any():
                order = np.argsort(ps[mine]) if k > 0 else np.argsort(-ps[mine])
                ax.step(
                    ps[mine][order], ang[mine][order], where="post", lw=1, color=colour, label=name
                )
        ax.plot(ps, cmd, "--", color="gray", lw=0.8, label="commanded (mean line)")
        if (~near).any():
            ax.plot(
                ps[~near],
                np.clip(ang[~near], cmd.min(), cmd.max()),
                "x",
                color="red",
                ms=4,
                label="off the floor line (left out)",
            )
        lo, hi = np.percentile(cmd, [0, 100])
        ax.set_ylim(lo - 0.5, hi + 0.5)
        band = result["deadband_ticks"]
        ax.set_title(
            "dead band: the servo moves every "
            + (f"{band:.0f} ticks" if band else "? ticks")
            + " (thesis Fig. 4.4)",
            fontsize=10,
        )
        ax.set_xlabel("PWM (ticks)")
        ax.set_ylabel("measured angle (deg)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = directory / f"{stem}_stairs.png"
        _save_atomic(fig, path)
        paths.append(path)
    return paths
