"""The report's figures (matplotlib, Agg backend), each saved as PNG and SVG under figures/.

The shape picture shows the original and the adversarial mesh side by side, the grasp's contacts on each,
and the adversarial surface coloured by per-vertex displacement: the attack keeps the topology, so vertex i
of the adversarial mesh is the image of vertex i of the original and |adv_i - orig_i| is the displacement.
The meshes are drawn rasterised inside the SVG so the vector file stays the size of the PNG.
"""

from __future__ import annotations

import functools
import io
from pathlib import Path
from collections.abc import Callable
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import trimesh
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

from advgrasp_xsim.reports.benchmark.document import Figure

#: 100 dpi and no text under 10 pt: 13.9 px in the PNG, so the page may scale a figure to 72 % and its text is
#: still at least 10 px at 100 % zoom (the browser test checks the scale).
DPI = 100
FONT_PT = 10.0
SMALL_PT = 10.0
plt.rcParams.update({"font.size": FONT_PT, "axes.titlesize": FONT_PT + 1, "axes.labelsize": FONT_PT,
                     "xtick.labelsize": SMALL_PT, "ytick.labelsize": SMALL_PT, "legend.fontsize": SMALL_PT,
                     "figure.titlesize": FONT_PT + 1})
VARIANT_COLOURS = {"origin": "#000000", "alc": "#d62728", "ags": "#9467bd", "advgrasp": "#8c564b"}
CLASSIFIER_COLOUR = "#9467bd"
ENGINE_COLOURS = {"pybullet": "#1f77b4", "mujoco": "#ff7f0e", "sapien": "#2ca02c", "analytic": "#7f7f7f"}


def min_text_px(fig: Any) -> float | None:
    """The smallest visible text of a figure in PNG pixels (points x DPI / 72)."""
    from matplotlib.text import Text

    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    return min(sizes) * DPI / 72.0 if sizes else None


def _save(fig: Any, figures: Path, name: str, caption: str, svg: bool = True, palette: bool = False) -> Figure:
    """PNG (and SVG); `palette`: a 256-colour PNG, 40 % of the size for the shaded shape pictures."""
    figures.mkdir(parents=True, exist_ok=True)
    text_px = min_text_px(fig)
    png = figures / f"{name}.png"
    if palette:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=DPI, bbox_inches="tight", format="png")
        buf.seek(0)
        with Image.open(buf) as im:
            im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    else:
        fig.savefig(png, dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    svg_path = figures / f"{name}.svg" if svg else None
    if svg_path is not None:
        fig.savefig(svg_path, dpi=DPI, bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    return Figure(name, caption, png, svg_path, text_px)


def displacement(original: trimesh.Trimesh, adversarial: trimesh.Trimesh) -> np.ndarray | None:
    """Per-vertex displacement in metres, or None when the meshes do not share their topology."""
    if original.vertices.shape != adversarial.vertices.shape or original.faces.shape != adversarial.faces.shape:
        return None
    return np.linalg.norm(np.asarray(adversarial.vertices) - np.asarray(original.vertices), axis=1)


def _view(contacts: np.ndarray | None) -> tuple[float, float]:
    """Elevation and azimuth (degrees): the camera 50 degrees round from the first contact's side, so the faces
    the fingers touch (where an attack deforms) are in view rather than edge-on."""
    if contacts is None or len(contacts) < 1:
        return 25.0, -60.0
    d = contacts[0] - contacts.mean(axis=0)
    if np.linalg.norm(d[:2]) < 1e-9:
        return 25.0, -60.0
    return 25.0, float(np.degrees(np.arctan2(d[1], d[0]))) - 50.0


def _shade(mesh: trimesh.Trimesh) -> np.ndarray:
    """A fixed head light: 0.45 .. 0.95 per face, so flat colours still show the shape."""
    normals = np.asarray(mesh.face_normals)
    return 0.45 + 0.5 * np.clip(normals @ np.array([0.3, -0.4, 0.87]) / np.linalg.norm([0.3, -0.4, 0.87]),
                                0.0, 1.0)


def _draw(ax: Any, mesh: trimesh.Trimesh, colours: np.ndarray | None, contacts: np.ndarray | None,
          view: tuple[float, float], lo: np.ndarray, hi: np.ndarray) -> None:
    tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    coll = Poly3DCollection(tris, linewidths=0.0)
    shade = _shade(mesh)[:, None]
    base = np.full((len(tris), 3), 0.85) if colours is None else np.asarray(colours)[:, :3]
    coll.set_facecolor(np.c_[np.clip(base * (0.35 + 0.75 * shade), 0, 1), np.ones(len(tris))])
    coll.set_rasterized(True)
    ax.computed_zorder = False
    ax.add_collection3d(coll)
    if contacts is not None and len(contacts):
        ax.scatter(contacts[:, 0], contacts[:, 1], contacts[:, 2], c="red", s=45, depthshade=False,
                   edgecolors="black", linewidths=0.6)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.view_init(*view)
    ax.set_axis_off()


def shape_figure(figures: Path, name: str, title: str, original: trimesh.Trimesh | None,
                 adversarial: trimesh.Trimesh | None, contacts_before: list[list[float]] | None,
                 contacts_after: list[list[float]] | None, svg: bool = True) -> Figure | None:
    """Original and adversarial shape with contacts; displacement (mm) as colour. None without both meshes."""
    if original is None or adversarial is None:
        return None
    disp = displacement(original, adversarial)
    if disp is None:
        return None
    cb = np.asarray(contacts_before, dtype=float) if contacts_before else None
    ca = np.asarray(contacts_after, dtype=float) if contacts_after else None
    both = np.vstack([original.vertices, adversarial.vertices])
    centre = 0.5 * (both.max(axis=0) + both.min(axis=0))
    half = 0.5 * (both.max(axis=0) - both.min(axis=0)).max() * np.ones(3)
    ext = 0.5 * (both.max(axis=0) - both.min(axis=0))
    half = np.maximum(ext, 0.35 * half)
    lo, hi = centre - half, centre + half
    view = _view(cb)
    disp_mm = 1000.0 * disp
    vmax = max(float(disp_mm.max()), 1e-6)
    cmap = plt.get_cmap("viridis")
    face_disp = disp_mm[np.asarray(adversarial.faces)].mean(axis=1)
    colours = cmap(face_disp / vmax)
    fig = plt.figure(figsize=(7.4, 3.4))
    grid = fig.add_gridspec(1, 3, width_ratios=[1.0, 1.0, 0.04], wspace=0.05)
    ax0 = fig.add_subplot(grid[0, 0], projection="3d")
    ax1 = fig.add_subplot(grid[0, 1], projection="3d")
    cax = fig.add_subplot(grid[0, 2])
    _draw(ax0, original, None, cb, view, lo, hi)
    _draw(ax1, adversarial, colours, ca, view, lo, hi)
    ax0.set_title("original")
    ax1.set_title(f"adversarial (max {vmax:.2f} mm)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0.0, vmax))
    fig.colorbar(sm, cax=cax, label="displacement (mm)")
    fig.suptitle(title)
    return _save(fig, figures, name, f"{title}: original and adversarial shape, contacts in red, "
                                     "displacement in mm as colour", svg, palette=True)


def deformation_chart(figures: Path, rows: list[dict[str, Any]], methods: list[str]) -> Figure | None:
    """The paper's bar chart: mean Chamfer, Hausdorff and l2 (mm) per object and method."""
    if not rows:
        return None
    objects = sorted({r["object"] for r in rows})
    measures = (("chamfer_m", "Chamfer"), ("hausdorff_m", "Hausdorff"), ("l2_m", "l2"))
    if len(objects) <= 4:  # side by side
        fig, axes = plt.subplots(1, 3, figsize=(min(11.0, max(7.0, 2.2 * len(objects) + 1.0)), 3.6))
    else:  # stacked, one wide panel per measure
        fig, axes = plt.subplots(3, 1, figsize=(min(11.0, max(7.0, 0.5 * len(objects) * max(1, len(methods)) / 2
                                                              + 1.5)), 9.0))
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(objects))
    for ax, (field, label) in zip(axes, measures):
        for i, m in enumerate(methods):
            vals = []
            for o in objects:
                v = [r[field] for r in rows if r["object"] == o and r["method"] == m and r[field] is not None]
                vals.append(1000.0 * float(np.mean(v)) if v else np.nan)
            ax.bar(x + (i - (len(methods) - 1) / 2) * width, vals, width, label=m)
        ax.set_xticks(x, objects, rotation=45, ha="right")
        ax.set_title(f"{label} (mm)")
    axes[0].legend()
    fig.tight_layout()
    return _save(fig, figures, "deformation", "Deformation per object and method: mean over the object's "
                                              "attacked grasps, in mm")


def _finish(fig: Any, axes: Any, figures: Path, name: str, caption: str, ylabel: str | None = None,
            legend: bool = True) -> Figure:
    """A row of panels: the y label on the first, the legend beside the last, tight layout, saved."""
    if ylabel is not None:
        axes[0][0].set_ylabel(ylabel)
    if legend:
        axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.tight_layout()
    return _save(fig, figures, name, caption)


def _rate_bars(ax: Any, groups: list[str], series: list[tuple[str, str, str | None]],
               rate: Callable[[str, str], Any]) -> None:
    """Grouped bars of rates (confidence.Rate: k/n with its Wilson interval as an error bar); no bar where n is 0."""
    width = 0.8 / max(1, len(series))
    x = np.arange(len(groups))
    for i, (key, label, colour) in enumerate(series):
        vals, lo, hi = [], [], []
        for g in groups:
            r = rate(g, key)
            ok = r is not None and r.n and r.low is not None
            v = r.k / r.n if ok else np.nan
            vals.append(v)
            lo.append(v - r.low if ok else 0.0)
            hi.append(r.high - v if ok else 0.0)
        ax.bar(x + (i - (len(series) - 1) / 2) * width, vals, width, label=label, color=colour,
               yerr=[lo, hi], capsize=3, error_kw={"elinewidth": 1.0, "ecolor": "#333333"})
    ax.set_xticks(x, groups)
    ax.set_ylim(0, 1.05)


def success_chart(figures: Path, rate: Callable[[str, str, str], Any], methods: list[str], metrics: list[str],
                  engines: list[str]) -> Figure | None:
    """Attack success per method and engine (and the analytic prediction), one panel per metric, 95 % Wilson
    intervals as error bars. `rate(metric, method, engine)` -> Rate or None."""
    if not methods or not metrics:
        return None
    from advgrasp_xsim.reports.benchmark.verdicts import METRIC_LABELS

    fig, axes = plt.subplots(1, len(metrics), figsize=(2.3 * len(metrics) + 1.6, 3.1), squeeze=False,
                             sharey=True)
    series = [(e, e, ENGINE_COLOURS.get(e)) for e in engines + ["analytic"]]
    for ax, metric in zip(axes[0], metrics):
        _rate_bars(ax, methods, series, functools.partial(rate, metric))
        ax.set_title(METRIC_LABELS[metric])
    caption = ("Attack success per method and engine (grey: the analytic prediction), fraction of the attacks "
               "each engine judged, with 95 % Wilson intervals")
    return _finish(fig, axes, figures, "success", caption, "attacks that succeeded")


def survival_chart(figures: Path, thresholds: dict[tuple[str, str], list[float]], engines: list[str],
                   variants: list[str], max_n: float) -> Figure | None:
    """MinGF survival: the fraction of grasps held against the grip force, one panel per engine, one curve per
    variant. `thresholds[(engine, variant)]`: per grasp the force from which it holds (inf: not at `max_n`)."""
    if not any(thresholds.values()):
        return None
    fig, axes = plt.subplots(1, len(engines), figsize=(2.4 * len(engines) + 1.4, 3.1), squeeze=False, sharey=True)
    grid = np.linspace(0.0, max_n, 501)
    for ax, e in zip(axes[0], engines):
        for v in variants:
            t = np.asarray(thresholds.get((e, v), []), dtype=float)
            if t.size == 0:
                continue
            held = (t[None, :] <= grid[:, None]).mean(axis=1)
            ax.step(grid, held, where="post", color=VARIANT_COLOURS.get(v), lw=2.0 if v == "origin" else 1.4,
                    label=f"{v} ({t.size})")
        ax.set_title(e)
        ax.set_xlabel("grip force per finger (N)")
        ax.set_xlim(0, max_n)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    caption = ("MinGF survival: fraction of grasps held against the grip force (a grasp holds from its MinGF on), "
               "original and each method, one panel per engine; number of grasps in brackets")
    return _finish(fig, axes, figures, "survival", caption, "grasps held (1 kg)")


def kappa_chart(figures: Path, pairs: dict[str, dict[tuple[str, str], tuple[float | None, int]]],
                fleiss: dict[str, tuple[float | None, int]], engines: list[str]) -> Figure | None:
    """Engine agreement: pairwise Cohen's kappa per metric (bars), Fleiss' kappa over all engines in the title."""
    from advgrasp_xsim.reports.benchmark.verdicts import METRIC_LABELS

    metrics = [m for m in pairs if pairs[m]]
    if not metrics or len(engines) < 2:
        return None
    labels = [f"{a[:2]}–{b[:2]}" for a, b in next(iter(pairs.values()))]
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.3 * len(metrics) + 0.6, 3.1), squeeze=False, sharey=True)
    for ax, metric in zip(axes[0], metrics):
        vals = [np.nan if k is None else k for k, _ in pairs[metric].values()]
        ax.bar(np.arange(len(vals)), vals, 0.6, color="#4c72b0")
        for i, v in enumerate(vals):
            ax.text(i, (0 if np.isnan(v) else max(v, 0)) + 0.03, "—" if np.isnan(v) else f"{v:.2f}", ha="center")
        ax.set_xticks(np.arange(len(vals)), labels)
        ax.axhline(0, color="#333333", lw=0.8)
        ax.set_ylim(-0.5, 1.1)
        k, n = fleiss.get(metric, (None, 0))
        ax.set_title(f"{METRIC_LABELS[metric]}: Fleiss {'—' if k is None else f'{k:.2f}'} ({n})")
    caption = ("Engine agreement on the attack verdicts: Cohen's kappa of each engine pair (py pybullet, mu mujoco, "
               "sa sapien) and Fleiss' kappa over all engines (attacks every engine judged in brackets)")
    return _finish(fig, axes, figures, "agreement", caption, "Cohen's kappa, engine pair", legend=False)


def dnn_chart(figures: Path, rate: Callable[[str, str, str], Any], engines: list[str],
              groups: list[str]) -> Figure | None:
    """The method's DNN-vs-physics figure per engine: the proportion judged good by the classifier and held by
    physics, original and each method's adversarial grasps, with 95 % Wilson intervals.
    `rate(engine, group, judge)` -> Rate or None, judge 'classifier' or 'physics'."""
    if not engines or not groups:
        return None
    fig, axes = plt.subplots(1, len(engines), figsize=(2.4 * len(engines) + 1.4, 3.1), squeeze=False, sharey=True)
    for ax, e in zip(axes[0], engines):
        _rate_bars(ax, groups, [("classifier", "classifier good", CLASSIFIER_COLOUR),
                                ("physics", "physics held", ENGINE_COLOURS.get(e))],
                   functools.partial(rate, e))
        ax.set_title(e)
        ax.tick_params(axis="x", rotation=30)
    caption = ("Original and adversarial grasps judged good by the classifier and held by physics (the hold trial at "
               "the --hold-force grip) in each engine, with 95 % Wilson intervals")
    return _finish(fig, axes, figures, "dnn_vs_physics", caption, "grasps judged good")


def reproduction_chart(figures: Path, values: dict[tuple[str, str, str], float], metrics: list[str],
                       variants: list[str], sets: list[str]) -> Figure | None:
    """The method's tables reproduced: per metric (two-finger grasps), the mean over the objects both have of
    each variant, for the paper and the engines. `values[(metric, set, variant)]`."""
    from advgrasp_xsim.reports.benchmark.verdicts import METRIC_LABELS, METRIC_UNITS

    metrics = [m for m in metrics if any(k[0] == m for k in values)]
    if not metrics:
        return None
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.4 * len(metrics) + 1.6, 3.1), squeeze=False)
    width = 0.8 / len(sets)
    x = np.arange(len(variants))
    colours = {**ENGINE_COLOURS, "paper": "#000000", "median": "#bcbd22"}
    for ax, metric in zip(axes[0], metrics):
        for i, name in enumerate(sets):
            ax.bar(x + (i - (len(sets) - 1) / 2) * width, [values.get((metric, name, v), np.nan) for v in variants],
                   width, label=name, color=colours.get(name))
        ax.set_xticks(x, variants, rotation=30)
        ax.set_title(f"{METRIC_LABELS[metric]} ({METRIC_UNITS[metric]})")
    caption = ("The method's Table 1 and Table 2 reproduced (two-finger grasps): mean over the objects the paper and "
               "the store share, per variant, the paper's values and each engine's")
    return _finish(fig, axes, figures, "reproduction", caption)
