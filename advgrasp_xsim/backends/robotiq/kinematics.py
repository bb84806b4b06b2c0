"""Forward kinematics of a Robotiq URDF (yourdfpy) for placement and collision checks, engine-free.

Every engine builds its own articulated hand; placement needs the same geometry before any engine exists:
the pads' front faces as a function of the driver joints, and the collision meshes of every link at a given
opening. Mimic joints follow the URDF's <mimic> elements (yourdfpy applies them).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import cast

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
def _load(urdf: Path):
    import yourdfpy

    try:
        return yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=True, load_collision_meshes=False,
                                  build_collision_scene_graph=False)
    except Exception as err:
        raise UserError(f"{urdf}: cannot read the URDF ({type(err).__name__}: {err})") from err


@lru_cache(maxsize=64)
def _collision_mesh(path: str, scale: tuple[float, float, float]) -> trimesh.Trimesh:
    m = cast(trimesh.Trimesh, trimesh.load(path, force="mesh", process=False))  # force="mesh": one Trimesh
    m.apply_scale(np.asarray(scale, dtype=float))
    return m


class UrdfKinematics:
    """The model's links at a joint configuration (names as in the URDF; unset joints at 0, mimics applied)."""

    def __init__(self, model: RobotiqModel):
        self.model = model
        self._urdf = _load(model.urdf)
        self._faces: dict[str, tuple[np.ndarray, np.ndarray]] = {}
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
        """4x4 transforms base link <- each link at `joints` (actuated joints not named are at 0)."""
        # every actuated joint is set (unnamed ones to 0): the parsed model is shared, so no earlier call's
        # configuration may leak into this one
        self._urdf.update_cfg({n: np.float64(joints.get(n, 0.0)) for n in self._urdf.actuated_joint_names})
        return {name: np.asarray(self._urdf.get_transform(name, self.model.base_link), dtype=float) for name in links}

    def pad_faces(self, joints: dict[str, float]) -> PadFaces:
        """The pads' front faces at `joints`: each pad link's contact face (`pad_face_local`) carried by the link."""
        T = self.transforms(joints, self.model.pad_links)
        centres, normals = [], []
        for link in self.model.pad_links:
            c, n = self.pad_face_local(link)
            centres.append(T[link][:3, :3] @ c + T[link][:3, 3])
            normals.append(T[link][:3, :3] @ n)
        return PadFaces(np.array(centres), np.array(normals))

    def pad_face_local(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """Centre and inward unit normal (toward the object) of a pad's contact face, in the pad link's frame.

        A box pad (2F-85): the face across its thinnest side that looks toward the hand's axis (base z) with the
        hand open. A mesh pad (the 3-Finger's distal phalanx): the mesh's flat face at its largest y in the
        mesh's own frame (the inner face near the fingertip, about 17 x 31 mm), its centre the middle of that face.
        """
        if link not in self._faces:
            col = self._urdf.link_map[link].collisions
            if not col:
                raise UserError(f"{self.model.urdf}: link {link} has no collision geometry")
            origin = np.asarray(col[0].origin if col[0].origin is not None else np.eye(4), dtype=float)
            g = col[0].geometry
            if g.box is not None:
                size = np.asarray(g.box.size, dtype=float)
                axis = int(np.argmin(size))
                n_local = origin[:3, :3][:, axis]
                T = self.transforms({}, [link])[link]
                centre_base = T[:3, :3] @ origin[:3, 3] + T[:3, 3]
                inward = -centre_base.copy()
                inward[2] = 0.0
                if float((T[:3, :3] @ n_local) @ inward) < 0:
                    n_local = -n_local
                centre = origin[:3, 3] + n_local * size[axis] / 2
            else:
                scale = tuple(float(x) for x in (g.mesh.scale if g.mesh.scale is not None else (1, 1, 1)))
                mesh = _collision_mesh(str(self.model.urdf.parent / g.mesh.filename), scale)
                v = mesh.vertices
                face = v[v[:, 1] > v[:, 1].max() - 1e-4]
                centre_mesh = np.array([(face[:, 0].min() + face[:, 0].max()) / 2, v[:, 1].max(),
                                        (face[:, 2].min() + face[:, 2].max()) / 2])
                centre = origin[:3, :3] @ centre_mesh + origin[:3, 3]
                n_local = origin[:3, :3] @ np.array([0.0, 1.0, 0.0])
            self._faces[link] = (centre, n_local / np.linalg.norm(n_local))
        return self._faces[link]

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
