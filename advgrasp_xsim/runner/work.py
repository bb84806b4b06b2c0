"""Running one job in whatever process it lands in (a local worker or a Ray task): attack, measure, classify.

`execute(payload, meshes)` returns plain JSON data: {"status", "reason", "record": fields for the result
record, "mesh_obj": the adversarial OBJ text (attacks)}. It never writes the store (the driver does) and
never raises for a job's own failure: an exception becomes status "failed" with a one-line reason; a
simulation that goes bad becomes "invalid"; a grasp the articulated hand cannot execute becomes
"unreachable" (a verdict about the hand, kept like a result). Meshes come by sha256 from `meshes` (a callable
returning a path), so the same code runs against the store's mesh directory or against texts shipped to a cluster.

A worker keeps its last set-up engine scene per engine (`SceneCache`): consecutive measurements of the same
mesh, grasp, engine and fingertips (the four metrics) reuse it; `Backend.reset` returns it to its built
state before every trial, so the results are those of a fresh scene.

Test hook (tests only): `ADVGRASP_BENCH_FAULT="<text>:<action>[;...]"` makes a job whose label contains
<text> raise (`raise`), end its process (`exit`, `segv`, `sigkill`) or hang (`hang`), to test crash and
timeout handling.
"""

from __future__ import annotations

import ctypes
import dataclasses
import importlib
import math
import os
import signal
import time
from pathlib import Path
from typing import Any
from collections.abc import Callable

from advgrasp_xsim import __version__ as PACKAGE_VERSION
from advgrasp_xsim.backends.forked import cpu_seconds
from advgrasp_xsim.errors import HandUnreachable, UserError
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject, from_mesh, read_mesh_file

FAULT_ENV = "ADVGRASP_BENCH_FAULT"
MeshPath = Callable[[str], Path]


def strict(data: Any) -> Any:
    """A copy of JSON-like data with every non-finite float replaced by None (the store's JSON is strict)."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: strict(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [strict(v) for v in data]
    return data


def _fault(label: str) -> None:
    for spec in filter(None, os.environ.get(FAULT_ENV, "").split(";")):
        text, _, action = spec.rpartition(":")
        if text in label:
            _inject(label, action)


def _inject(label: str, action: str) -> None:
    if action == "raise":
        raise RuntimeError(f"injected fault in {label}")
    if action == "exit":
        os._exit(3)
    if action == "segv":
        ctypes.string_at(0)  # reads address 0: a real segmentation fault
    if action == "hang":
        time.sleep(3600)
    if action == "sigkill":
        os.kill(os.getpid(), signal.SIGKILL)


class SceneCache:
    """The last set-up backend per engine, keyed by the job's scene."""

    def __init__(self) -> None:
        self.scenes: dict[str, tuple[str, Any]] = {}

    def get(self, engine: str, scene: str, build: Callable[[], Any]) -> Any:
        have = self.scenes.get(engine)
        if have is not None and have[0] == scene:
            return have[1]
        if have is not None:
            have[1].close()
        backend = build()
        self.scenes[engine] = (scene, backend)
        return backend

    def drop(self, engine: str) -> None:
        have = self.scenes.pop(engine, None)
        if have is not None:
            try:
                have[1].close()
            except Exception:  # noqa: BLE001 - a broken scene is being thrown away anyway
                pass


_SCENES = SceneCache()
_OBJECTS: dict[tuple[str, str], RigidObject] = {}


def load_variant(spec: dict[str, Any], sha: str, meshes: MeshPath) -> RigidObject:
    """The object a job works on: the mesh `sha` with the suite object's mass (CoM and inertia from the mesh)."""
    o = spec["object"]
    variant = spec.get("variant", "origin")
    name = o["source"] if variant == "origin" else f"{o['source']}#{variant}"
    key = (sha, name)
    if key not in _OBJECTS:
        if len(_OBJECTS) > 8:
            _OBJECTS.clear()
        _OBJECTS[key] = from_mesh(read_mesh_file(meshes(sha)), mass=o["mass_kg"], name=name, source=o["source"])
    return _OBJECTS[key]


def execute(payload: dict[str, Any], meshes: MeshPath) -> dict[str, Any]:
    """Run one job; see the module docstring for the returned data."""
    t0, c0 = time.perf_counter(), cpu_seconds()
    kind, spec = payload["kind"], payload["spec"]
    try:
        _fault(payload["label"])
        if kind == "attack":
            out = _attack(spec, payload["meshes"], meshes)
        elif kind == "measure":
            out = _measure(spec, payload["meshes"], meshes, payload.get("scene"))
        elif kind == "classify":
            out = _classify(spec, payload["meshes"], meshes)
        else:
            raise ValueError(f"unknown job kind {kind!r}")
    except HandUnreachable as err:
        out = {"status": "unreachable", "reason": str(err), "record": {}}
    except UserError as err:
        out = {"status": "failed", "reason": str(err), "record": {}}
    except Exception as err:  # noqa: BLE001 - a job's failure is recorded with its reason; the run goes on
        if kind == "measure":
            _SCENES.drop(spec["engine"])
        out = {"status": "failed", "reason": f"{type(err).__name__}: {err}".splitlines()[0][:500], "record": {}}
    out.setdefault("record", {})
    out["record"].setdefault("package_version", PACKAGE_VERSION)
    out["record"]["job_seconds"] = time.perf_counter() - t0
    out["record"]["cpu_seconds"] = cpu_seconds() - c0  # forked runs (SAPIEN MaxED) included
    return strict(out)


def _attack(spec: dict[str, Any], shas: dict[str, str], meshes: MeshPath) -> dict[str, Any]:
    import trimesh

    from advgrasp_xsim.attack.run import AttackParams, run_attack

    obj = load_variant({**spec, "variant": "origin"}, shas["origin"], meshes)
    grasp = Grasp.model_validate(spec["grasp"]["grasp"])
    params = AttackParams.model_validate(spec["params"])
    result, adv = run_attack(obj, grasp, params, ContactModel.model_validate(spec["contact_model"]),
                             tuple(spec["gravity"]))
    text = trimesh.exchange.obj.export_obj(adv, include_normals=False, include_texture=False, include_color=False)
    d = result.deformation
    record = {"lc_before": result.lc_before, "lc_after": result.lc_after, "gs_before": result.gs_before,
              "gs_after": result.gs_after, "chamfer_m": d.chamfer_m, "hausdorff_m": d.hausdorff_m, "l2_m": d.l2_m,
              "diagonal_m": d.bbox_diagonal_m, "evaluations": result.evaluations, "seconds": result.seconds,
              "result": result.model_dump(mode="json")}
    return {"status": "done", "reason": None, "record": record, "mesh_obj": text}


def _measure(spec: dict[str, Any], shas: dict[str, str], meshes: MeshPath, scene: str | None) -> dict[str, Any]:
    from advgrasp_xsim.backends.registry import get_backend
    from advgrasp_xsim.protocols.measure import UNITS, MetricOptions, analytic_prediction, measure

    obj = load_variant(spec, shas["variant"], meshes)
    # contact-exact geometry needs the mesh the attack deformed; a copy, as the loaded objects are shared
    origin = (load_variant({**spec, "variant": "origin"}, shas["origin"], meshes)
              if spec.get("collision") == "contact-exact" else None)
    obj = dataclasses.replace(obj, deformed_from=origin)
    grasp = Grasp.model_validate(spec["grasp"]["grasp"])
    cm = ContactModel.model_validate(spec["contact_model"])
    engine, metric = spec["engine"], spec["metric"]

    def build() -> Any:
        b = get_backend(engine, gripper_model=spec.get("gripper_model", "parametric"))
        b.setup(obj, grasp, cm, spec["fingertip"])
        return b

    backend = _SCENES.get(engine, scene or "", build)
    geometry = {"collision": backend.pieces.method, "collision_pieces": len(backend.pieces.hulls)}
    if metric == "hold":
        out = _hold(backend, spec)
        out["record"].update(geometry)
        return out
    opts = MetricOptions(**spec["options"])
    analytic = analytic_prediction(obj, grasp, cm, metric, opts)
    res = measure(backend, metric, spec["mode"], opts, analytic)
    status = "invalid" if res.status == "invalid" else "done"
    record = {"engine_version": res.engine_version, "value": res.value, "bound": res.bound,
              "bound_value": res.bound_value, "protocol_status": res.status, "unit": UNITS[metric],
              "resolution": res.resolution, "analytic": analytic, "trials": res.trials,
              "wall_seconds": res.wall_seconds, "result": res.model_dump(mode="json"), **geometry}
    reason = "; ".join(res.invalid_reasons) or None if status == "invalid" else None
    return {"status": status, "reason": reason, "record": record}


def _hold(backend: Any, spec: dict[str, Any]) -> dict[str, Any]:
    """The physics verdict: one fresh trial at the grip the driver resolved (`options.grip_force_n`: the
    absolute force, or F x the original's MinGF); held unless released or moved beyond the thresholds."""
    from advgrasp_xsim.protocols.trial import run_trial

    o = spec["options"]
    r = run_trial(backend, o["grip_force_n"], o["mass_kg"])
    record: dict[str, Any] = {"engine_version": backend.version, "unit": "m", "trials": 1,
                              "grip_force_n": o["grip_force_n"],
                              "wall_seconds": r.wall_seconds, "result": r.model_dump(mode="json")}
    if not r.valid:
        record["protocol_status"] = "invalid"
        return {"status": "invalid", "reason": "; ".join(r.invalid_reasons) or "invalid trial", "record": record}
    held = (not r.released and r.displacement_m is not None and r.rotation_deg is not None
            and r.displacement_m <= o["distance_m"] and r.rotation_deg <= o["rotation_deg"])
    record.update({"value": r.displacement_m, "bound": "=", "bound_value": r.displacement_m, "held": held,
                   "protocol_status": "held" if held else "slipped"})
    return {"status": "done", "reason": None, "record": record}


def classifier_function(name: str) -> Callable[..., list[float]]:
    """`pointnetgpd` (or another name) -> advgrasp_xsim.dnn.api.score_grasps; `package.module:callable` -> it."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            fn = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise UserError(f"classifier {name!r} cannot be imported: {err}") from None
        return lambda obj, grasps, seed: fn(obj, grasps, seed=seed)
    try:
        api = importlib.import_module("advgrasp_xsim.dnn.api")
    except ImportError as err:
        raise UserError(f"classifier {name!r} needs advgrasp_xsim.dnn ({err})") from None
    return lambda obj, grasps, seed: api.score_grasps(obj, grasps, classifier=name, seed=seed)


def _classify(spec: dict[str, Any], shas: dict[str, str], meshes: MeshPath) -> dict[str, Any]:
    obj = load_variant(spec, shas["variant"], meshes)
    grasp = Grasp.model_validate(spec["grasp"]["grasp"])
    scores = list(classifier_function(spec["classifier"])(obj, [grasp], spec["seed"]))
    if len(scores) != 1 or not math.isfinite(float(scores[0])) or not 0.0 <= float(scores[0]) <= 1.0:
        return {"status": "failed", "reason": f"classifier returned {scores!r}, not one score in [0, 1]",
                "record": {}}
    score = float(scores[0])
    return {"status": "done", "reason": None,
            "record": {"score": score, "good": score >= spec["threshold"], "threshold": spec["threshold"],
                       "result": {"scores": [score]}}}
