"""A single-view depth camera, rendered by ray casting the mesh (trimesh), with Gaussian depth noise.

PointNetGPD sees what a depth camera sees: one side of the object, noisy, never the full mesh. Model:
- pinhole, 320 x 240 pixels, fx = fy = 262.5 px, cx = 159.5, cy = 119.5 (the Kinect v1 / PrimeSense
  640 x 480 intrinsics binned 2 x 2; 1.9 mm per pixel at 0.5 m); OpenCV axes (x right, y down, z forward);
- a pixel's ray hits the first triangle it meets (occlusion included); the measured depth is the true depth
  plus N(0, sigma) with sigma = 1 mm (`DEPTH_NOISE_M`), the point moving along its ray;
- only the pixels whose rays can reach a region of interest are cast (the bounding rectangle of the projected
  region's corners): the rest of the image would be cropped away anyway.

Camera pose rule (`grasp_camera`): the camera looks at the gripper-frame origin from `CAMERA_DISTANCE_M`
(0.5 m), from the hand's side: view direction -x tilted by `CAMERA_TILT_DEG` (30 degrees) toward finger 0
(+y), i.e. where a wrist camera above the approaching hand would be; image x is the gripper's z axis. The
tilt makes one contact face visible (a camera exactly along the approach sees the jaw faces edge-on).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from advgrasp_xsim.dnn.frame import CLOSING_HALF_EXTENTS_M, GripperFrame

DEPTH_NOISE_M = 0.001
CAMERA_DISTANCE_M = 0.5
CAMERA_TILT_DEG = 30.0


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels; pixel centres at integer (u, v)."""

    width: int = 320
    height: int = 240
    fx: float = 262.5
    fy: float = 262.5
    cx: float = 159.5
    cy: float = 119.5


@dataclass(frozen=True)
class Camera:
    """Intrinsics and pose: `position` (3,) and `rotation` (3, 3, columns = camera x, y, z axes), object frame."""

    intrinsics: Intrinsics
    position: np.ndarray
    rotation: np.ndarray

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (n, 2) of object-frame points in front of the camera."""
        c = (np.asarray(points, dtype=float) - self.position) @ self.rotation
        k = self.intrinsics
        z = np.maximum(c[:, 2], 1e-9)
        return np.column_stack([k.fx * c[:, 0] / z + k.cx, k.fy * c[:, 1] / z + k.cy])


def look_at(target: np.ndarray, position: np.ndarray, right_hint: np.ndarray,
            intrinsics: Intrinsics = Intrinsics()) -> Camera:
    """A camera at `position` whose optical axis passes through `target`, image x as near `right_hint` as can be."""
    z = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.asarray(right_hint, dtype=float) - z * float(np.asarray(right_hint, dtype=float) @ z)
    if np.linalg.norm(x) < 1e-6:
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = helper - z * float(helper @ z)
    x = x / np.linalg.norm(x)
    return Camera(intrinsics, np.asarray(position, dtype=float), np.column_stack([x, np.cross(z, x), z]))


def grasp_camera(frame: GripperFrame, distance_m: float = CAMERA_DISTANCE_M, tilt_deg: float = CAMERA_TILT_DEG,
                 azimuth_deg: float = 0.0, intrinsics: Intrinsics = Intrinsics()) -> Camera:
    """The camera of the pose rule: from the hand's side, tilted `tilt_deg` from -x toward finger 0.

    `azimuth_deg` turns the tilt about x, from +y (finger 0) toward +z; the shipped rule uses 0 (training
    jitters tilt, azimuth and distance).
    """
    x, y, z = frame.rotation.T
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    view = -x * np.cos(t) + (y * np.cos(a) + z * np.sin(a)) * np.sin(t)
    return look_at(frame.origin, frame.origin + distance_m * view, z, intrinsics)


def region_corners(frame: GripperFrame, half_extents: np.ndarray = CLOSING_HALF_EXTENTS_M) -> np.ndarray:
    """The 8 corners (8, 3) of a gripper-frame box, object frame."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return frame.to_object(signs * half_extents)


def _pixel_window(camera: Camera, roi: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    k = camera.intrinsics
    if roi is None:
        u0, v0, u1, v1 = 0, 0, k.width - 1, k.height - 1
    else:
        uv = camera.project(roi)
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 1
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, k.width - 1), min(v1, k.height - 1)
    if u1 < u0 or v1 < v0:
        return np.zeros(0), np.zeros(0)
    uu, vv = np.meshgrid(np.arange(u0, u1 + 1), np.arange(v0, v1 + 1))
    return uu.ravel().astype(float), vv.ravel().astype(float)


def _window_triangles(triangles: np.ndarray, camera: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The front-facing triangles (t, 3, 3) whose projection can overlap the pixel window (conservative culling).

    A ray from outside a closed, outward-wound mesh first meets a face turned toward the camera, so faces
    turned away are dropped too.
    """
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    triangles = triangles[np.einsum("tk,tk->t", normals, triangles[:, 0] - camera.position) < 0]
    c = (triangles.reshape(-1, 3) - camera.position) @ camera.rotation
    c = c.reshape(-1, 3, 3)
    k = camera.intrinsics
    front = np.all(c[:, :, 2] > 1e-6, axis=1)
    z = np.where(c[:, :, 2] > 1e-6, c[:, :, 2], 1.0)
    pu, pv = k.fx * c[:, :, 0] / z + k.cx, k.fy * c[:, :, 1] / z + k.cy
    overlap = ((pu.max(1) >= u.min() - 1) & (pu.min(1) <= u.max() + 1)
               & (pv.max(1) >= v.min() - 1) & (pv.min(1) <= v.max() + 1))
    return triangles[~front | overlap]


def _first_hits_dense(triangles: np.ndarray, origin: np.ndarray, directions: np.ndarray,
                      chunk: int = 128) -> np.ndarray:
    """Ray parameter of each ray's nearest hit (inf for a miss): Moller-Trumbore, rays x triangles broadcast.

    All rays share one `origin` (a camera). Same test and tolerances as `advgrasp_xsim.contacts.first_hits`
    (barycentric tolerance 1e-9, determinant 1e-12), vectorised over blocks of rays instead of a ray loop.
    """
    a = triangles[:, 0]
    e1, e2 = triangles[:, 1] - a, triangles[:, 2] - a
    s = origin - a  # (T, 3): the same for every ray
    q = np.cross(s, e1)  # (T, 3)
    t_out = np.full(len(directions), np.inf)
    for i in range(0, len(directions), chunk):
        d = directions[i:i + chunk, None, :]  # (R, 1, 3)
        p = np.cross(d, e2[None])  # (R, T, 3)
        det = np.einsum("rtk,tk->rt", p, e1)
        ok = np.abs(det) > 1e-12
        inv = 1.0 / np.where(ok, det, 1.0)
        u = np.einsum("rtk,tk->rt", p, s) * inv
        v = np.einsum("rk,tk->rt", directions[i:i + chunk], q) * inv
        t = np.einsum("tk,tk->t", e2, q)[None, :] * inv
        tol = 1e-9
        hit = ok & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol) & (t > 0)
        t_out[i:i + chunk] = np.where(hit, t, np.inf).min(axis=1)
    return t_out


def render(mesh: trimesh.Trimesh, camera: Camera, rng: np.random.Generator, roi: np.ndarray | None = None,
           noise_m: float = DEPTH_NOISE_M, caster: str = "culled") -> np.ndarray:
    """The depth camera's points (n, 3), object frame, metres: one per pixel whose ray meets the mesh.

    `roi` (k, 3): cast only the pixels covering these points' projection (None: the whole image). Points are
    ordered by pixel (row-major), so the noise drawn from `rng` is reproducible. `caster`: "culled" (default)
    casts against the front faces in the window's frustum with an exact float64 Moller-Trumbore test
    (the one of `advgrasp_xsim.contacts.first_hits`, vectorised over rays); "trimesh" uses trimesh's rtree
    ray caster on the whole mesh. Both
    give the same first hits (tested); the culled one is several times faster on these small windows, where
    every long camera ray's bounding box overlaps hundreds of triangles in trimesh's rtree.
    """
    u, v = _pixel_window(camera, roi)
    if len(u) == 0:
        return np.zeros((0, 3))
    k = camera.intrinsics
    d_cam = np.column_stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)])
    d_obj = (d_cam / np.linalg.norm(d_cam, axis=1, keepdims=True)) @ camera.rotation.T
    origins = np.broadcast_to(camera.position, d_obj.shape)
    if caster == "trimesh":
        locs, ray_idx, _ = trimesh.ray.ray_triangle.RayMeshIntersector(mesh).intersects_location(
            origins, d_obj, multiple_hits=False)
        order = np.argsort(ray_idx, kind="stable")
        locs = locs[order]
    elif caster == "culled":
        tris = _window_triangles(np.asarray(mesh.triangles, dtype=float), camera, u, v)
        if len(tris) == 0:
            return np.zeros((0, 3))
        t = _first_hits_dense(tris, camera.position, d_obj)
        hit = np.isfinite(t)
        locs = origins[hit] + t[hit, None] * d_obj[hit]
    else:
        raise ValueError(f"unknown caster {caster!r}")
    if len(locs) == 0:
        return np.zeros((0, 3))
    if noise_m > 0:
        # Depth (camera z) noise moves the point along its own ray: scale the ray length by (z + e) / z.
        z = (locs - camera.position) @ camera.rotation[:, 2]
        scale = 1.0 + rng.normal(0.0, noise_m, size=len(z)) / z
        locs = camera.position + (locs - camera.position) * scale[:, None]
    return locs
