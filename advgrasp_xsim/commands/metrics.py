"""`advgrasp-xsim metrics`: analytic LC, GS, force closure and minimal grip force of one grasp."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table

from advgrasp_xsim.commands import common
from advgrasp_xsim.metrics import evaluate_grasp


def command(
    object: str = common.ObjectOpt,
    grasp: Path | None = common.GraspOpt,
    gripper: str = common.GripperOpt,
    mass: float | None = common.MassOpt,
    mu: float | None = common.MuOpt,
    gamma: float | None = common.GammaOpt,
    gravity: str | None = common.GravityOpt,
    objects_dir: Path | None = common.ObjectsDirOpt,
    json: bool = common.JsonOpt,
) -> None:
    """Analytic grasp metrics: LC, GS (epsilon quality), force closure, minimal grip force."""
    cm = common.contact_model(mu, gamma)
    g = common.parse_gravity(gravity)
    obj = common.object_from_options(object, mass, objects_dir)
    gr = common.grasp_from_options(obj, grasp, gripper)
    m = evaluate_grasp(obj, gr, cm, g)
    if json:
        common.print_json({"object": obj.name, "gripper": gr.gripper, **m.model_dump()})
        return
    t = Table(title=f"{obj.name}, {gr.gripper}, mu {cm.mu}, gamma {cm.gamma} m, {m.mass} kg")
    t.add_column("metric")
    t.add_column("value", justify="right")
    t.add_row("lift capability LC", f"{m.lc:.4f}")
    t.add_row("grasp stability GS", f"{m.gs:.5f}")
    t.add_row("force closure", "yes" if m.force_closure else "no")
    t.add_row("min grip force per finger", "none balances gravity" if m.min_grip_force_n is None
              else f"{m.min_grip_force_n:.3f} N")
    t.add_row("centre of mass (m)", ", ".join(f"{x:.4f}" for x in m.com))
    for i, (p, n) in enumerate(zip(m.contacts, m.normals)):
        t.add_row(f"finger {i} contact (m) / normal", f"({', '.join(f'{x:.4f}' for x in p)}) / "
                  f"({', '.join(f'{x:.3f}' for x in n)})")
    from rich.console import Console

    Console().print(t)
