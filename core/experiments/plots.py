"""PNG plots and shape pictures (matplotlib, Agg backend, headless).

Shape pictures follow the thesis's figures (ground truth, combined shape,
projected shape), drawn fast: each shape gets a 3-D scatter of its surface
voxels plus three orthographic views (depth maps along +x, +y, -z, i.e.
seen from -x, -y and from above), with touched (contact) voxels and path
voxels marked. One picture at R = 40 takes well under 2 s.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.geometry import surface_voxels
from core.io import atomic_write_bytes

_AXES = ("x", "y", "z")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | Path, dpi: int = 100, tight: bool = True) -> None:
    """Save a figure atomically as PNG and close it (``tight`` costs a second draw)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    _pyplot().close(fig)
    atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------- curves
def jaccard_plot(
    path: str | Path,
    curves: Mapping[str, Sequence[float]],
    upper_bounds: Mapping[str, float] | None = None,
    title: str = "",
    spreads: Mapping[str, Sequence[float]] | None = None,
) -> None:
    """Jaccard index vs touch (touch 0 = before any touch), one line per curve.

    ``spreads`` (same keys) draws a +-1 std band; ``upper_bounds`` draws the
    best-single-hypothesis and oracle-weights levels as dashed lines.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, values in curves.items():
        ys = np.asarray(values, dtype=float)
        x = np.arange(ys.size)
        ax.plot(x, ys, marker="o", ms=3, label=label)
        if spreads is not None and label in spreads:
            s = np.asarray(spreads[label], dtype=float)
            ax.fill_between(x, ys - s, ys + s, alpha=0.15)
    if upper_bounds:
        styles = {"best_single": ":", "oracle_weights": "--"}
        for key, value in upper_bounds.items():
            if key in styles and value is not None:
                ax.axhline(float(value), color="grey", ls=styles.get(key, "-."), lw=1, label=key)
    ax.set_xlabel("touch")
    ax.set_ylabel("Jaccard index")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def runs_plot(
    path: str | Path,
    groups: Mapping[str, Sequence[Sequence[float]]],
    named: Mapping[str, Sequence[tuple[str, Sequence[float]]]] | None = None,
    title: str = "",
) -> None:
    """Every run's gain ``J_t - J_0`` per touch, one panel per group: the runs in thin grey,
    their mean in black, the ``named`` runs (label, curve) of each group in colour. Where a
    mean rises, runs that fall or stall stay visible.

    Args:
        groups: group name -> the Jaccard curves (touch 0 first) of its runs.
        named: group name -> (label, Jaccard curve) of the runs to pick out.
    """
    plt = _pyplot()
    names = list(groups)
    cols = min(4, max(len(names), 1))
    rows = -(-len(names) // cols) if names else 1
    size = (max(3.6 * cols, 6.5), max(2.7 * rows, 3.6) + 0.3)  # room for the title
    fig, axes = plt.subplots(rows, cols, figsize=size, squeeze=False)
    named = dict(named or {})
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.axis("off")
            continue
        name = names[k]
        curves = [np.asarray(c, dtype=float) for c in groups[name]]
        for c in curves:
            ax.plot(np.arange(c.size), c - c[0], color="grey", lw=0.6, alpha=0.35)
        sizes = {c.size for c in curves}
        if len(sizes) == 1 and curves:
            gains = np.stack([c - c[0] for c in curves])
            ax.plot(np.arange(gains.shape[1]), gains.mean(axis=0), color="black", lw=1.8,
                    label="mean over runs")  # fmt: skip
        for label, picked in named.get(name, []):
            y = np.asarray(picked, dtype=float)
            ax.plot(np.arange(y.size), y - y[0], lw=1.2, label=label)
        below = sum(1 for c in curves if c[-1] < c[0] - 1e-12)
        ax.axhline(0.0, color="grey", lw=0.8, ls=":")
        ax.set_title(f"{name}\n{len(curves)} runs, {below} end below J_0", fontsize=7)
        ax.set_xlabel("touch", fontsize=7)
        ax.set_ylabel("J_t - J_0", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=5, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    _save(fig, path, dpi=90, tight=False)


def discrepancy_histogram(path: str | Path, distances: Sequence[float], title: str = "") -> None:
    """Histogram of contact-voxel distances (voxels) between two probes on the same lines."""
    plt = _pyplot()
    d = np.asarray([x for x in distances if x is not None], dtype=float)
    fig, ax = plt.subplots(figsize=(6, 4))
    if d.size:
        # voxel distances take discrete values (0, 1, sqrt 2, sqrt 3, 2, ...): one bar each
        values, counts = np.unique(np.round(d, 3), return_counts=True)
        colours = ["tab:green" if v <= np.sqrt(3) + 1e-6 else "tab:red" for v in values]
        ax.bar(np.arange(values.size), counts, color=colours, edgecolor="black")
        ax.set_xticks(np.arange(values.size), [f"{v:.2f}".rstrip("0").rstrip(".") for v in values])
        ax.set_title(
            f"{title}\n{int(np.count_nonzero(d <= np.sqrt(3) + 1e-6))}/{d.size} contacts within "
            "the 26-neighbourhood (green)",
            fontsize=9,
        )
    else:
        ax.text(0.5, 0.5, "no touch where both probes made contact", ha="center", va="center")
        ax.set_title(title, fontsize=9)
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("contact voxel distance (voxels)")
    ax.set_ylabel("touches")
    _save(fig, path)


# ---------------------------------------------------------------------- shapes
def depth_map(occupied: NDArray[np.bool_], axis: int, reverse: bool = False) -> NDArray[np.float64]:
    """Shading in [0, 1] of the first occupied voxel seen along ``axis`` (NaN where none).

    1 = nearest to the viewer. ``reverse`` looks from the high-index side.
    The result is indexed by the two remaining axes in increasing order.
    """
    occ = np.asarray(occupied, dtype=bool)
    if reverse:
        occ = np.flip(occ, axis=axis)
    n = occ.shape[axis]
    hit = occ.any(axis=axis)
    first = np.argmax(occ, axis=axis).astype(float)
    shade = 1.0 - 0.75 * first / max(n - 1, 1)
    return np.where(hit, shade, np.nan)


def _drop(points: NDArray[np.int64], axis: int) -> NDArray[np.int64]:
    keep = [d for d in range(3) if d != axis]
    return np.asarray(points, dtype=np.int64).reshape(-1, 3)[:, keep]


def shape_pictures(
    path: str | Path,
    ground_truth: NDArray[np.bool_],
    combined: NDArray[np.floating],
    projected: NDArray[np.bool_],
    contact_voxels: NDArray[np.int64] | None = None,
    path_voxels: NDArray[np.int64] | None = None,
    title: str = "",
    max_points: int = 6000,
) -> None:
    """The thesis's three shapes, with touched and path voxels marked.

    Rows: ground truth, combined shape (soft, colour = value), projected
    shape (combined >= 0.5). Columns: 3-D scatter of surface voxels, then
    depth maps seen from -x, -y and from above (+z looking down); for the
    combined shape an "X-ray" instead (values summed along the view, scaled
    to [0, 1]), which shows where the hypotheses disagree.

    Args:
        ground_truth: (R,R,R) bool.
        combined: (R,R,R) float in [0, 1].
        projected: (R,R,R) bool.
        contact_voxels: (M,3) voxel indices observed occupied (red crosses).
        path_voxels: (K,3) voxel indices observed empty (small cyan dots).
    """
    plt = _pyplot()
    gt = np.asarray(ground_truth, dtype=bool)
    comb = np.asarray(combined, dtype=float)
    proj = np.asarray(projected, dtype=bool)
    contact = (
        np.zeros((0, 3), np.int64)
        if contact_voxels is None
        else np.asarray(contact_voxels, np.int64).reshape(-1, 3)
    )
    pathv = (
        np.zeros((0, 3), np.int64)
        if path_voxels is None
        else np.asarray(path_voxels, np.int64).reshape(-1, 3)
    )
    shape = gt.shape
    comb_occ = comb >= 0.1
    rows = [
        ("ground truth", gt, None),
        ("combined", comb_occ, comb),
        ("projected", proj, None),
    ]
    views = [(0, False, "seen from -x"), (1, False, "seen from -y"), (2, True, "seen from above")]
    fig = plt.figure(figsize=(13, 9.5))
    rng = np.random.default_rng(0)
    for r, (name, occ, values) in enumerate(rows):
        ax = fig.add_subplot(3, 4, 4 * r + 1, projection="3d")
        surf = np.argwhere(surface_voxels(occ))
        if surf.shape[0] > max_points:
            surf = surf[np.sort(rng.choice(surf.shape[0], max_points, replace=False))]
        if surf.size:
            if values is None:
                colour = surf[:, 2]
                ax.scatter(
                    *surf.T,
                    c=colour,
                    cmap="magma",
                    vmin=-0.3 * shape[2],
                    vmax=shape[2],
                    s=4,
                    marker="s",
                    depthshade=True,
                )
            else:
                colour = values[tuple(surf.T)]
                ax.scatter(
                    *surf.T, c=colour, cmap="viridis", vmin=0, vmax=1, s=4, marker="s", alpha=0.6
                )
        if contact.size:
            ax.scatter(*contact.T, c="red", s=18, marker="x")
        if pathv.size:
            ax.scatter(*pathv.T, c="tab:cyan", s=1, alpha=0.3)
        ax.set_xlim(0, shape[0])
        ax.set_ylim(0, shape[1])
        ax.set_zlim(0, shape[2])
        ax.set_box_aspect((1, 1, 1))
        for setter, n in (
            (ax.set_xticks, shape[0]),
            (ax.set_yticks, shape[1]),
            (ax.set_zticks, shape[2]),
        ):
            setter([0, n // 2, n])
        ax.set_title(
            f"{name} ({int(np.count_nonzero(occ if values is None else comb >= 0.5))} vox)",
            fontsize=9,
        )
        ax.tick_params(labelsize=6)
        for c, (axis, rev, label) in enumerate(views):
            ax2 = fig.add_subplot(3, 4, 4 * r + 2 + c)
            keep = [d for d in range(3) if d != axis]
            if values is None:
                img = depth_map(occ, axis, reverse=rev)
                ax2.imshow(
                    img.T, origin="lower", cmap="magma", vmin=0, vmax=1, interpolation="nearest"
                )
            else:
                # X-ray: the soft occupancy summed along the view, scaled to [0, 1]
                img = values.sum(axis=axis)
                img = img / max(float(img.max()), 1e-12)
                img = np.where(img < 0.01, np.nan, img)
                ax2.imshow(
                    img.T, origin="lower", cmap="viridis", vmin=0, vmax=1, interpolation="nearest"
                )
            if pathv.size:
                p2 = _drop(pathv, axis)
                ax2.scatter(p2[:, 0], p2[:, 1], c="tab:cyan", s=1, alpha=0.4)
            if contact.size:
                c2 = _drop(contact, axis)
                ax2.scatter(c2[:, 0], c2[:, 1], c="red", s=14, marker="x")
            ax2.set_xticks(np.linspace(0, shape[keep[0]], 3).round())
            ax2.set_yticks(np.linspace(0, shape[keep[1]], 3).round())
            ax2.set_xlim(-0.5, shape[keep[0]] - 0.5)
            ax2.set_ylim(-0.5, shape[keep[1]] - 0.5)
            ax2.set_xlabel(_AXES[keep[0]], fontsize=7)
            ax2.set_ylabel(_AXES[keep[1]], fontsize=7)
            ax2.tick_params(labelsize=6)
            if r == 0:
                ax2.set_title(label, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.03, right=0.98, bottom=0.05, top=0.92, wspace=0.25, hspace=0.3)
    _save(fig, path, dpi=80, tight=False)


# ---------------------------------------------------------------------- film strip
#: colours of the film strip's error X-ray: right (in both), false (projected only), missed
_RIGHT = np.array([0.62, 0.62, 0.62])
_FALSE = np.array([0.86, 0.12, 0.10])
_MISSED = np.array([0.12, 0.35, 0.90])


def error_xray(
    projected: NDArray[np.bool_], truth: NDArray[np.bool_], axis: int
) -> NDArray[np.float64]:
    """An RGB image (A, B, 3) of where a projected shape is right and wrong, seen along ``axis``.

    Per pixel (the two other axes, in increasing order), over the voxels along the view:
    the shares of the voxels in either shape that are right (in both: grey), false (projected
    only: red) and missed (in the truth only: blue) mix the pixel's colour; white where
    neither shape has a voxel. A pixel's colour does not depend on where along the view the
    errors lie, so it shows errors hidden behind a right surface too.
    """
    p = np.asarray(projected, dtype=bool)
    g = np.asarray(truth, dtype=bool)
    right = (p & g).sum(axis=axis).astype(np.float64)
    false = (p & ~g).sum(axis=axis).astype(np.float64)
    missed = (~p & g).sum(axis=axis).astype(np.float64)
    total = right + false + missed
    share = np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)
    rgb = (
        (right * share)[..., None] * _RIGHT
        + (false * share)[..., None] * _FALSE
        + (missed * share)[..., None] * _MISSED
    )
    return np.where((total > 0)[..., None], rgb, 1.0)


def strip_touches(touches: int, columns: int = 16) -> list[int]:
    """The touches a film strip shows (0 = before the first): every one up to ``columns``,
    else ``columns`` of them evenly spread from 0 to ``touches``, both ends included."""
    k, c = int(touches), max(int(columns), 2)
    if k + 1 <= c:
        return list(range(k + 1))
    return sorted({int(round(x)) for x in np.linspace(0, k, c)})


def strip_note(outcome: str, effective_hypotheses: float, repeat: bool) -> str:
    """A film strip column's note: the touch's outcome unless a contact, the effective
    hypotheses after its update (when known), and ``repeat`` for a repeated touch."""
    parts = [] if outcome == "contact" else [outcome]
    if np.isfinite(effective_hypotheses):
        parts.append(f"eff. {effective_hypotheses:.1f}")
    if repeat:
        parts.append("repeat")
    return " ".join(parts)


def touch_strip(
    path: str | Path,
    ground_truth: NDArray[np.bool_],
    shapes: Mapping[int, NDArray[np.bool_]],
    jaccard: Sequence[float],
    lines: Mapping[int, tuple[Sequence[float], Sequence[float] | None, bool]] | None = None,
    notes: Mapping[int, str] | None = None,
    title: str = "",
) -> None:
    """The projected shape after each shown touch, as error X-rays (:func:`error_xray`).

    Columns: the touches in ``shapes`` (touch -> projected shape (R, R, R) bool; 0 = before
    the first touch), each titled with its Jaccard (``jaccard[t]``) and ``notes[t]``; rows:
    seen from -x, -y and from above, like :func:`shape_pictures`. ``lines[t] = (start, end,
    contact)`` (voxel coordinates; ``end`` the contact voxel, or the last voxel the touch
    observed empty, ``None`` when it observed none; ``contact``: whether ``end`` is a contact)
    draws touch t's line in its column, a contact as a black cross, an end without one as an
    open circle; every earlier contact is a small black dot. A collapse, or lines that keep
    landing on one patch, show at a glance.
    """
    plt = _pyplot()
    g = np.asarray(ground_truth, dtype=bool)
    shown = sorted(shapes)
    lines = dict(lines or {})
    notes = dict(notes or {})
    views = [(0, "seen from -x"), (1, "seen from -y"), (2, "seen from above")]
    # one image of every panel (rows: views, top to bottom; columns: touches), drawn on one
    # axes: a tenth of the artists of one axes a panel, and a third of the time
    size = max(g.shape)
    gap = max(2, size // 8)
    step = size + gap
    composite = np.ones((3 * step - gap, len(shown) * step - gap, 3))
    contacts = {
        t: np.asarray(end, dtype=np.float64)
        for t, (_, end, contact) in lines.items()
        if end is not None and contact
    }
    segments: list[NDArray[np.float64]] = []
    frames: list[NDArray[np.float64]] = []  # each panel's outline: the grid's edge
    dots: list[tuple[float, float]] = []
    crosses: list[tuple[float, float]] = []
    circles: list[tuple[float, float]] = []
    for col, t in enumerate(shown):
        x0 = col * step
        for row, (axis, _) in enumerate(views):
            y0 = (2 - row) * step
            keep = [d for d in range(3) if d != axis]
            img = error_xray(shapes[t], g, axis).transpose(1, 0, 2)  # rows keep[1], cols keep[0]
            composite[y0 : y0 + img.shape[0], x0 : x0 + img.shape[1]] = img
            box = (img.shape[1], img.shape[0])
            lx, ly, hx, hy = x0 - 0.5, y0 - 0.5, x0 + box[0] - 0.5, y0 + box[1] - 0.5
            frames.append(np.array([[lx, ly], [hx, ly], [hx, hy], [lx, hy], [lx, ly]]))
            for u, c in contacts.items():
                if u < t:
                    dots.append((x0 + c[keep[0]], y0 + c[keep[1]]))
            if t in lines:
                start, end, contact = lines[t]
                a = np.asarray(start, dtype=np.float64)[keep]
                b = a if end is None else np.asarray(end, dtype=np.float64)[keep]
                seg = _clip_segment(a, b, box)
                if seg is not None:
                    segments.append(seg + np.array([x0, y0], dtype=np.float64))
                (crosses if contact else circles).append((x0 + b[0], y0 + b[1]))
    width = 1.45 * len(shown) + 0.6
    fig, ax = plt.subplots(figsize=(width, 4.9))
    ax.imshow(composite, origin="lower", interpolation="nearest")
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(frames, colors="0.3", linewidths=0.6))
    if segments:
        ax.add_collection(LineCollection(segments, colors="black", linewidths=0.8))
    markers: list[tuple[list[tuple[float, float]], dict[str, Any]]] = [
        (dots, {"marker": ".", "ms": 2.5}),
        (crosses, {"marker": "x", "ms": 5, "mew": 1.2}),
        (circles, {"marker": "o", "ms": 3, "mfc": "none"}),
    ]
    for points, style in markers:
        if points:
            xy = np.asarray(points)
            ax.plot(xy[:, 0], xy[:, 1], ls="none", color="black", **style)
    ax.set_xlim(-1.0, composite.shape[1])  # half a pixel beyond the outer frames
    ax.set_ylim(-1.0, composite.shape[0])
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)
    for col, t in enumerate(shown):
        j = float(jaccard[t]) if t < len(jaccard) else float("nan")
        note = notes.get(t, "")
        head = (f"touch {t}" if t else "before") + f"\nJ {j:.3f}" + (f"\n{note}" if note else "")
        ax.text(col * step + size / 2, 3 * step - gap + 1, head, ha="center", va="bottom",
                fontsize=7)  # fmt: skip
    for row, (_, label) in enumerate(views):
        ax.text(-gap, (2 - row) * step + size / 2, label, ha="right", va="center", fontsize=7,
                rotation=90)  # fmt: skip
    key = (
        "grey right, red false (projected only), blue missed; x this touch's contact, "
        "o where a touch without one stopped"
    )
    fig.suptitle((f"{title}\n" if title else "") + key, fontsize=8)
    fig.subplots_adjust(left=0.03, right=0.995, bottom=0.01, top=0.78)
    _save(fig, path, dpi=80, tight=False)


def _clip_segment(
    a: NDArray[np.float64], b: NDArray[np.float64], box: tuple[int, int]
) -> NDArray[np.float64] | None:
    """The part (2, 2) of the segment ``a -> b`` (pixel coordinates) inside the panel
    ``[-0.5, box - 0.5]`` (Liang-Barsky), or ``None`` when none of it is."""
    lo = np.array([-0.5, -0.5])
    hi = np.array([box[0] - 0.5, box[1] - 0.5])
    d = b - a
    t0, t1 = 0.0, 1.0
    for k in range(2):
        if d[k] == 0.0:
            if not lo[k] <= a[k] <= hi[k]:
                return None
            continue
        ta, tb = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    if t0 > t1:
        return None
    return np.array([a + t0 * d, a + t1 * d])
