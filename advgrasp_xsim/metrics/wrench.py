"""Contact frames and contact wrench primitives of the soft-finger model, torques about the centre of mass.

A wrench is (force in N, torque in N m). For a unit normal force a contact can transmit any tangential
force up to mu and any twisting torque about its normal up to gamma (metres), independently.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from advgrasp_xsim.vecmath import cross, unit_rows


def tangent_frames(normals: np.ndarray, reference: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per unit normal (n, 3), forming right-handed frames (t1, t2, n).

    With a `reference` direction (3,) or (n, 3), e.g. the grasp's approach, t1 is its projection on each
    tangent plane, so the linearised friction cones move with the grasp under rigid motions (GS is then
    invariant). Where the reference is (nearly) along the normal, or none is given, a fixed axis is used.
    """
    helper = np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = cross(normals, helper)
    if reference is not None:
        ref = np.broadcast_to(np.asarray(reference, dtype=float), normals.shape)
        proj = ref - np.einsum("ij,ij->i", ref, normals)[:, None] * normals
        ok = np.einsum("ij,ij->i", proj, proj) > 1e-12
        t1 = np.where(ok[:, None], proj, t1)
    t1 = unit_rows(t1)
    t2 = cross(normals, t1)
    return t1, t2


def contact_maps(points: np.ndarray, normals: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Per-contact maps G_i (n, 6, 4) from local (f_n, f_t1, f_t2, tau_n) to the wrench about the CoM."""
    t1, t2 = tangent_frames(normals)
    axes = np.stack([normals, t1, t2], axis=2)  # (n, 3, 3): columns n, t1, t2
    G = np.zeros((len(points), 6, 4))
    G[:, :3, :3] = axes
    G[:, 3:, :3] = cross((points - com)[:, None, :], axes.transpose(0, 2, 1)).transpose(0, 2, 1)
    G[:, 3:, 3] = normals
    return G


def wrench_primitives(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    mu: float,
    gamma: float,
    cone_edges: int,
    torque_scale: float = 1.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """The method's GS primitives, (n * 2 * cone_edges, 6).

    Per contact, each friction-cone edge (unit normal force plus mu times a unit tangent) combined with each
    torsion sign (+gamma n and -gamma n added to the torque); torques multiplied by `torque_scale`.
    `reference` (the grasp's approach) orients the cone edges, see `tangent_frames`.
    """
    t1, t2 = tangent_frames(normals, reference)
    ca, sa = _edge_angles(cone_edges)
    # forces (n, m, 3)
    f = normals[:, None, :] + mu * (ca[None, :, None] * t1[:, None, :] + sa[None, :, None] * t2[:, None, :])
    tau = cross((points - com)[:, None, :], f)
    twist = gamma * normals[:, None, :]
    out = np.empty((len(points), cone_edges, 2, 6))
    out[:, :, :, :3] = f[:, :, None, :]
    out[:, :, 0, 3:] = (tau + twist) * torque_scale
    out[:, :, 1, 3:] = (tau - twist) * torque_scale
    return out.reshape(-1, 6)


@lru_cache(maxsize=8)
def _edge_angles(cone_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the cone edges' angles 2 pi k / m (cached: the same numbers on every call)."""
    ang = 2 * np.pi * np.arange(cone_edges) / cone_edges
    ca, sa = np.cos(ang), np.sin(ang)
    ca.setflags(write=False)
    sa.setflags(write=False)
    return ca, sa
