"""Forward kinematics of a Robotiq URDF (yourdfpy) for placement and collision checks, engine-free.

Every engine builds its own articulated hand; placement needs the same geometry before any engine exists:
the pads' front faces as a function of the driver joints, and the collision meshes of every link at a given
opening. Mimic joints follow the URDF's <mimic> elements (yourdfpy applies them).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from advgrasp_xsim.backends.robotiq.models import RobotiqModel
from advgrasp_xsim.errors import UserError


@dataclass(frozen=True)
class PadFaces:
    """Pad front-face centres and inward unit normals (n, 3), in the base link's frame, metres."""

    centres_m: np.ndarray
    normals: np.ndarray


@lru_cache(maxsize=4)
def _load(urdf: Path):  # noqa: ANN202 - yourdfpy.URDF
    import yourdfpy

    try:
        return yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=True, load_collision_meshes=False,
                                  build_collision_scene_graph=False)
    except Exception as err:  # noqa: BLE001 - any parse failure is a bad model file
        raise UserError(f"{urdf}: cannot read the URDF ({type(err).__name__}: {err})") from err


@lru_cache(maxsize=64)
def _collision_mesh(path: str, scale: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.load(path, force="mesh", process=False)
    m.apply_scale(np.asarray(scale, dtype=float))
    return m


class UrdfKinematics:
    """The model's links at a joint configuration (names as in the URDF; unset joints at 0, mimics applied)."""

    def __init__(self, model: RobotiqModel):
        self.model = model
        self._urdf = _load(model.urdf)
        self.joint_limits = {n: (float(j.limit.lower), float(j.limit.upper))
                             for n, j in self._urdf.joint_map.items() if j.limit is not None}

    def configure(self, drivers: dict[str, float]) -> dict[str, float]:
        """All moving joints for the given actuated-joint values (mimics expanded), as the engines should set them."""
        cfg = dict(drivers)
        for joint, (driver, mult, off) in self.model.mimic.items():
            if driver in drivers:
                cfg[joint] = mult * drivers[driver] + off
        return cfg

    def transforms(self, joints: dict[str, float], links: list[str] | tuple[str, ...]) -> dict[str, np.ndarray]:
        """4x4 transforms base link <- each link at `joints`."""
        actuated = {n: np.float64(v) for n, v in joints.items() if n in self._urdf.actuated_joint_names}
        self._urdf.update_cfg(actuated)
        return {l: np.asarray(self._urdf.get_transform(l, self.model.base_link), dtype=float) for l in links}

    def pad_faces(self, joints: dict[str, float]) -> PadFaces:
        """The pads' front faces: the box face of the pad link that looks toward the hand's axis (base z)."""
        T = self.transforms(joints, self.model.pad_links)
        half_t = self.model.pad_box_m[1] / 2
        centres, normals = [], []
        for link in self.model.pad_links:
            R, p = T[link][:3, :3], T[link][:3, 3]
            origin = self._collision_origin(link)
            centre = p + R @ origin[:3, 3]
            thick = R @ origin[:3, :3][:, self._thickness_axis(link)]
            inward = -centre.copy()
            inward[2] = 0.0
            n = thick if float(thick @ inward) > 0 else -thick
            centres.append(centre + half_t * n)
            normals.append(n)
        return PadFaces(np.array(centres), np.array(normals))

    def _collision_origin(self, link: str) -> np.ndarray:
        col = self._urdf.link_map[link].collisions
        if not col:
            raise UserError(f"{self.model.urdf}: link {link} has no collision geometry")
        return np.asarray(col[0].origin if col[0].origin is not None else np.eye(4), dtype=float)

    def _thickness_axis(self, link: str) -> int:
        """The pad box's axis whose size is the pad thickness (the smallest side)."""
        box = self._urdf.link_map[link].collisions[0].geometry.box
        if box is not None:
            return int(np.argmin(box.size))
        return 1

    def collision_meshes(self, joints: dict[str, float]) -> list[tuple[str, trimesh.Trimesh]]:
        """Every link's collision geometry at `joints`, in the base link's frame."""
        links = list(self._urdf.link_map)
        T = self.transforms(joints, links)
        root = self.model.urdf.parent
        out = []
        for link in links:
            for c in self._urdf.link_map[link].collisions:
                g = c.geometry
                if g.box is not None:
                    m = trimesh.creation.box(extents=np.asarray(g.box.size, dtype=float))
                elif g.mesh is not None:
                    scale = tuple(float(s) for s in (g.mesh.scale if g.mesh.scale is not None else (1, 1, 1)))
                    m = _collision_mesh(str(root / g.mesh.filename), scale)
                elif g.cylinder is not None:
                    m = trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length)
                elif g.sphere is not None:
                    m = trimesh.creation.icosphere(radius=g.sphere.radius)
                else:
                    continue
                origin = np.asarray(c.origin if c.origin is not None else np.eye(4), dtype=float)
                out.append((link, m.copy().apply_transform(T[link] @ origin)))
        return out
