"""The report's figures (matplotlib, Agg backend), each saved as PNG and SVG under figures/.

The shape picture shows the original and the adversarial mesh side by side, the grasp's contacts on each,
and the adversarial surface coloured by per-vertex displacement: the attack keeps the topology, so vertex i
of the adversarial mesh is the image of vertex i of the original and |adv_i - orig_i| is the displacement.
The meshes are drawn rasterised inside the SVG so the vector file stays the size of the PNG.
"""

from __future__ import annotations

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

DPI = 80
ENGINE_COLOURS = {"pybullet": "#1f77b4", "mujoco": "#ff7f0e", "sapien": "#2ca02c", "analytic": "#7f7f7f"}


def _save(fig: Any, figures: Path, name: str, caption: str, svg: bool = True, palette: bool = False) -> Figure:
    """PNG (and SVG); `palette`: a 256-colour PNG, 40 % of the size for the shaded shape pictures."""
    figures.mkdir(parents=True, exist_ok=True)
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
    return Figure(name, caption, png, svg_path)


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
    ax0.set_title("original", fontsize=9)
    ax1.set_title(f"adversarial (max {vmax:.2f} mm)", fontsize=9)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0.0, vmax))
    fig.colorbar(sm, cax=cax, label="displacement (mm)")
    fig.suptitle(title, fontsize=10)
    return _save(fig, figures, name, f"{title}: original and adversarial shape, contacts in red, "
                                     "displacement in mm as colour", svg, palette=True)


def deformation_chart(figures: Path, rows: list[dict[str, Any]], methods: list[str]) -> Figure | None:
    """The paper's bar chart: mean Chamfer, Hausdorff and l2 (mm) per object and method."""
    if not rows:
        return None
    objects = sorted({r["object"] for r in rows})
    measures = (("chamfer_m", "Chamfer"), ("hausdorff_m", "Hausdorff"), ("l2_m", "l2"))
    if len(objects) <= 4:  # side by side
        fig, axes = plt.subplots(1, 3, figsize=(max(7.0, 2.2 * len(objects) + 1.0), 3.3))
    else:  # stacked, one wide panel per measure
        fig, axes = plt.subplots(3, 1, figsize=(max(7.0, 0.5 * len(objects) * max(1, len(methods)) / 2 + 1.5),
                                                8.5))
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(objects))
    for ax, (field, label) in zip(axes, measures):
        for i, m in enumerate(methods):
            vals = []
            for o in objects:
                v = [r[field] for r in rows if r["object"] == o and r["method"] == m and r[field] is not None]
                vals.append(1000.0 * float(np.mean(v)) if v else np.nan)
            ax.bar(x + (i - (len(methods) - 1) / 2) * width, vals, width, label=m)
        ax.set_xticks(x, objects, rotation=45, ha="right", fontsize=7)
        ax.set_title(f"{label} (mm)", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, figures, "deformation", "Deformation per object and method: mean over the object's "
                                              "attacked grasps, in mm")


def _fraction_bars(panels: list[str], groups: list[str], series: list[tuple[str, str, str | None]],
                   counts: Callable[[str, str, str], tuple[int, int]], panel_width: float, ylabel: str,
                   legend_beside: bool = False) -> Any:
    """One panel per `panels` entry, grouped bars over `groups`, one bar per (key, label, colour) series, each
    bar the fraction k / n of `counts(panel, group, key)` (a gap where n is 0)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(panel_width * len(panels) + 0.5, 3.0), squeeze=False)
    width = 0.8 / len(series)
    x = np.arange(len(groups))
    for ax, panel in zip(axes[0], panels):
        for i, (key, label, colour) in enumerate(series):
            vals = []
            for g in groups:
                k, n = counts(panel, g, key)
                vals.append(k / n if n else np.nan)
            ax.bar(x + (i - (len(series) - 1) / 2) * width, vals, width, label=label, color=colour)
        ax.set_xticks(x, groups, fontsize=8)
        ax.set_ylim(0, 1)
        ax.set_title(panel, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    axes[0][0].set_ylabel(ylabel, fontsize=8)
    if legend_beside:
        axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    else:
        axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def transfer_chart(figures: Path, fractions: dict[tuple[str, str, str], tuple[int, int]], methods: list[str],
                   metrics: list[str], engines: list[str]) -> Figure | None:
    """Fraction of attacks that succeeded, per method, engine (and analytic) and metric."""
    if not fractions:
        return None
    series = [(e, e, ENGINE_COLOURS.get(e)) for e in engines + ["analytic"]]
    fig = _fraction_bars(metrics, methods, series, lambda metric, m, e: fractions.get((m, metric, e), (0, 0)),
                         3.0, "fraction succeeded")
    return _save(fig, figures, "transfer", "Fraction of attacks that succeeded, per method, engine and metric "
                                            "(grey: the analytic prediction)")


def dnn_chart(figures: Path, good: dict[tuple[str, str, str], tuple[int, int]], classifiers: list[str],
              engines: list[str]) -> Figure | None:
    """The method's DNN-vs-physics figure: the proportion of original and of adversarial grasps judged good by
    each classifier and held by physics in each engine. `good` maps (classifier, group, judge) to (k, n), judge
    "classifier" or an engine name."""
    if not good:
        return None
    series = [("classifier", "classifier", "#9467bd")] + [(e, f"held in {e}", ENGINE_COLOURS.get(e)) for e in engines]
    fig = _fraction_bars(classifiers, ["original", "adversarial"], series,
                         lambda clf, g, judge: good.get((clf, g, judge), (0, 0)), 3.4, "fraction judged good",
                         legend_beside=True)
    return _save(fig, figures, "dnn_vs_physics", "Original and adversarial grasps judged good by the classifier "
                                                 "and held by physics in each engine (50 N, 1 kg; bad beyond "
                                                 "0.03 m or 10 degrees)")
