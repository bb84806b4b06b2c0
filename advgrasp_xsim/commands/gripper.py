"""`advgrasp-xsim gripper calibrate|place`: the articulated Robotiq hand's pad-force calibration and placement.

`calibrate` measures an engine's actuator command -> pad normal force curve over the stroke on rigid test
blocks (backends/robotiq/calibration.py) and writes it where `--gripper-model robotiq` reads it (or to --out).
`place` shows where the hand goes for a grasp, and whether it collides before closing.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from advgrasp_xsim.backends.registry import available_engines
from advgrasp_xsim.commands import common, options
from advgrasp_xsim.jsonout import dumps
from advgrasp_xsim.progress import make_progress

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="The articulated Robotiq grippers: calibrate pad force per engine, place the hand for a grasp.")


@app.command("calibrate")
def calibrate(
    engine: str = options.choice_option("pybullet", "--engine", choices=available_engines(), noun="engine",
                                        help="physics engine: " + ", ".join(available_engines())),
    gripper: str = common.GripperOpt,
    out: Path | None = options.out_file_option(None, "--out", help="curve file to write (JSON); default: the "
                                               "shipped calibration the robotiq backends read"),
    json_out: bool = common.JsonOpt,
) -> None:
    """Measure the command -> pad force curve of the Robotiq hand in one engine and write it."""
    from advgrasp_xsim.backends.robotiq.calibration import measure_transmission, save_transmission

    with make_progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       console=common.console, disable=json_out) as progress:
        task = progress.add_task(f"calibrating {engine}", total=None)

        def tick(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        curve = measure_transmission(engine, gripper, progress=tick)
    path = save_transmission(curve, out)
    if json_out:
        print(dumps({**curve.model_dump(), "path": str(path)}))
        return
    t = Table(title=f"{curve.model} in {curve.engine_version}: mean pad force (N) per command ({curve.command_unit})")
    t.add_column("width (mm)")
    for c in curve.commands:
        t.add_column(f"{c:g}", justify="right")
    t.add_column("gain (N/unit)", justify="right")
    t.add_column("offset (N)", justify="right")
    for w, row, g, o in zip(curve.widths_m, curve.pad_force_n, curve.gain_n_per_unit, curve.offset_n):
        t.add_row(f"{w * 1000:.0f}", *["invalid" if f is None else f"{f:.2f}" for f in row], f"{g:.3f}", f"{o:.2f}")
    common.console.print(t)
    common.console.print(f"written: {path}")


@app.command("place")
def place(
    object_source: str = common.ObjectOpt,
    grasp: Path | None = common.GraspOpt,
    gripper: str = common.GripperOpt,
    mass: float | None = common.MassOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json_out: bool = common.JsonOpt,
) -> None:
    """Where the Robotiq hand starts for a grasp (base pose, opening, pad centres); an error if it collides."""
    from advgrasp_xsim.backends.decomposition import convex_pieces
    from advgrasp_xsim.backends.grippers import build_gripper
    from advgrasp_xsim.backends.robotiq.models import robotiq_model
    from advgrasp_xsim.backends.robotiq.placement import place_hand

    obj = common.object_from_options(object_source, mass, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper)
    pieces = convex_pieces(obj)
    geometry = build_gripper(obj, gr, "pad", pieces.all_vertices(), pieces.all_triangles())
    p = place_hand(obj, gr, geometry, robotiq_model(gr.gripper))
    data = {"object": obj.name, "model": p.model.key, "base_position_m": p.base_pose.position.tolist(),
            "base_quaternion_xyzw": p.base_pose.quaternion.tolist(), "approach": p.approach.tolist(),
            "width_m": p.width_m, "clearance_m": p.clearance_m, "joints_start_rad": p.joints_start,
            "joints_contact_rad": p.joints_contact, "pad_centres_m": p.pad_centres_m.tolist(), "collision": "none"}
    if json_out:
        print(dumps(data))
        return
    t = Table(title=f"{p.model.key} on {obj.name}: no link touches the object at the start opening")
    t.add_column("quantity")
    t.add_column("value")
    t.add_row("base position (m)", ", ".join(f"{x:.4f}" for x in p.base_pose.position))
    t.add_row("base quaternion (x, y, z, w)", ", ".join(f"{x:.4f}" for x in p.base_pose.quaternion))
    t.add_row("grasp width (mm)", f"{p.width_m * 1000:.1f}")
    t.add_row("start clearance per side (mm)", f"{p.clearance_m * 1000:.1f}")
    for name, q in p.joints_start.items():
        if name in p.model.actuated:
            t.add_row(f"{name} start / contact (rad)", f"{q:.4f} / {p.joints_contact[name]:.4f}")
    common.console.print(t)
