"""Documented engine deviations: measured ways an engine departs from the method's contact model.

One registry, read by the agreement properties (advgrasp_xsim.testing, tests/agreement), the cross-engine
property and the benchmark report (which labels a cross-engine disagreement with the deviation that explains
it). Each entry cites where it was measured (docs/AGREEMENT.md findings, docs/ENGINES.md). Nothing here
changes a simulation; it only names what is known.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Deviation:
    """A measured departure of one engine (or of all engines) from the analytic model."""

    key: str
    engines: tuple[str, ...]
    summary: str
    where: str
    #: Which direction the engine's MinGF moves against the analytic / other engines: "higher", "lower", "either".
    mingf_effect: str = "either"


DEVIATIONS: tuple[Deviation, ...] = (
    Deviation("mujoco-coupled-cone", ("mujoco",),
              "MuJoCo's condim-4 elliptic cone couples sliding and torsional friction: "
              "(f_t / mu f_n)^2 + (tau / gamma f_n)^2 <= 1, up to 41 % more force where a grasp needs both",
              "docs/AGREEMENT.md Finding 5", "higher"),
    Deviation("sapien-narrow-face-torsion", ("sapien",),
              "PhysX applies the torsion patch radius only to single-anchor patches: 11-15 % more force when "
              "torsion must be carried on a face narrower than the fingertip",
              "docs/AGREEMENT.md Finding 6", "higher"),
    Deviation("sapien-torsion-creep", ("sapien",),
              "when torsion carries the load the object keeps turning during lift and hold and can cross the "
              "10 degree slip limit (analytic 6.92 N, PyBullet 7.0 N, SAPIEN 9.6 N)",
              "docs/ENGINES.md (SAPIEN), docs/AGREEMENT.md", "higher"),
    Deviation("off-centre-tilt", ("pybullet", "mujoco", "sapien"),
              "with the CoM off the grasp centre the object tilts within the 10 degree limit until the squeeze "
              "couple carries the moment: simulated MinGF below the analytic one (up to -37 %)",
              "docs/AGREEMENT.md Finding 1", "lower"),
    Deviation("convex-hull-fill", ("pybullet", "mujoco", "sapien"),
              "engines collide with CoACD convex pieces, which fill small dents an attack makes at the contacts",
              "docs/AGREEMENT.md Finding 4", "either"),
)

#: Engines whose friction cone couples sliding and torsion (the lift properties' premise in those engines).
COUPLED_FRICTION: dict[str, str] = {
    e: d.summary for d in DEVIATIONS if d.key == "mujoco-coupled-cone" for e in d.engines
}


def deviations_for(engine: str) -> list[Deviation]:
    """The documented deviations that concern `engine`."""
    return [d for d in DEVIATIONS if engine in d.engines]
