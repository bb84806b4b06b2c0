"""The agreement properties as plain functions: run one generated case in one engine, return the numbers and
the verdict. Used by the hypothesis tests (tests/agreement/test_*.py, users' tests), the `check` command and
`benchmarks/agreement.py`. No pytest or hypothesis imports here.

Every check returns a `Record`: `ok` is True or False when the property applies to the case and None when
its premise does not hold (the tests `assume` it away; the benchmark counts it as skipped). `text()` is the
readable account that a failing, shrunk example prints: the object, the grasp and both numbers.
SI units: N, kg, m, s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from advgrasp_xsim.backends.base import Disturbance
from advgrasp_xsim.backends.registry import get_backend
from advgrasp_xsim.contacts import resolve_contacts
from advgrasp_xsim.errors import UserError
from advgrasp_xsim.metrics.evaluate import evaluate_grasp
from advgrasp_xsim.metrics.lift import max_disturbance
from advgrasp_xsim.models import ContactModel, Grasp
from advgrasp_xsim.objects import RigidObject
from advgrasp_xsim.protocols import maxlm, mingf
from advgrasp_xsim.protocols.fibonacci import fibonacci_sphere
from advgrasp_xsim.protocols.measure import MetricOptions, measure
from advgrasp_xsim.protocols.result import ProtocolResult
from advgrasp_xsim.protocols.trial import run_disturbance, settled_hold
from advgrasp_xsim.protocols.tolerances import analytic_min_force, lift_gravity, lift_tolerance_n

from advgrasp_xsim.testing.cases import AnyCase

FINGERTIP = "point"
#: Order agreement applies to two grasps whose analytic minimal forces differ by more than this factor.
ORDER_RATIO = 1.25
#: Closure: the grip force (N) held while disturbed, as in MaxED.
CLOSURE_GRIP_N = 50.0
#: Closure: GS above this counts as clear force closure (GS is in the wrench units of docs/METRICS.md).
CLEAR_GS = 1e-3
#: Closure: disturbance directions tried (Fibonacci sphere, as MaxED's), and what "a small force" is for a
#: grasp without force closure: this fraction of the grip force.
CLOSURE_DIRECTIONS = 16
SMALL_FORCE_FRACTION = 0.2
#: Attack agreement applies when the attack lowered LC by more than this fraction.
ATTACK_LC_MARGIN = 0.10
#: Lift properties in an engine that couples sliding and torsional friction (backends.deviations.COUPLED_FRICTION)
#: apply where coupling them changes the analytic minimal force by at most this fraction (`coupled_min_force`).
COUPLING_MARGIN = 0.02


#: The four verdicts a record can have (`Record.verdict`).
VERDICTS = ("pass", "fail", "explained", "n/a")


@dataclass
class Record:
    """One property checked on one case in one engine (or, for the cross-engine property, in several).

    `ok`: True / False when the property applies, None when its premise does not hold. `explained_by`: the keys
    of documented engine deviations (advgrasp_xsim.backends.deviations) whose premise applies to a failing case
    and whose measured size covers it (advgrasp_xsim.testing.explain): such a record is "explained", not passed.
    """

    prop: str
    engine: str
    case: str
    ok: bool | None
    numbers: dict[str, Any] = field(default_factory=dict)
    why: str = ""
    wall_s: float = 0.0
    explained_by: tuple[str, ...] = ()

    @property
    def verdict(self) -> str:
        """pass, fail, explained (a failure a documented deviation accounts for) or n/a."""
        if self.ok is None:
            return "n/a"
        if self.ok:
            return "pass"
        return "explained" if self.explained_by else "fail"

    @property
    def failed(self) -> bool:
        """The property applies, does not hold, and no documented deviation explains it."""
        return self.verdict == "fail"

    def text(self) -> str:
        nums = ", ".join(f"{k} {_fmt(v)}" for k, v in self.numbers.items())
        verdict = {True: "holds", False: "FAILS", None: "does not apply"}[self.ok]
        if self.explained_by:
            verdict = "differs, explained by " + ", ".join(self.explained_by)
        return f"[{self.prop} in {self.engine}] {verdict}: {self.why}\n  case: {self.case}\n  numbers: {nums}"

    def assert_holds(self) -> None:
        """Raise AssertionError with the readable account when the record is a failure (not n/a, not explained).
        In a hypothesis test call `assume(rec.ok is not None)` first, so inapplicable cases are not counted."""
        if self.failed:
            raise AssertionError(self.text())


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _value(res: ProtocolResult) -> float | None:
    """The measured value; a capped search gives its bound (MinGF <= 0.2 N, MaxLM >= cap); else None."""
    if res.status == "ok":
        return res.value
    if res.status == "capped":
        return res.bound_value
    return None


def _describe(res: ProtocolResult) -> str:
    return res.display + (f" ({res.invalid_reasons[0]})" if res.invalid_reasons else "")


def _backend(engine: str, obj: RigidObject, grasp: Grasp, cm: ContactModel):
    b = get_backend(engine)
    b.setup(obj, grasp, cm, FINGERTIP)
    return b


def _measurable(force_n: float) -> bool:
    """The whole lift tolerance band lies below MinGF's 50 N start, so any agreeing answer can be measured."""
    return math.isfinite(force_n) and force_n + lift_tolerance_n(force_n) < mingf.START_N


def _analytic(case: AnyCase, engine_config) -> tuple[float, float]:
    """(uncorrected, lift-corrected) analytic minimal grip force (N) for the case's mass."""
    obj, gr, cm = case.object(), case.grasp, case.contact_model
    return (analytic_min_force(obj, gr, cm, obj.mass, engine_config.gravity_m_s2),
            analytic_min_force(obj, gr, cm, obj.mass, lift_gravity(engine_config)))


def _mingf(b, mass_kg: float, guess: float | None) -> ProtocolResult:
    return measure(b, "mingf", "fast", MetricOptions(mass_kg=mass_kg), analytic=guess)


# -------------------------------------------------------------------------------------- 1. lift agreement
def lift_agreement(engine: str, case: AnyCase) -> Record:
    """Simulated MinGF within max(10 %, 0.5 N) of the lift-corrected analytic minimal grip force."""
    t0 = time.perf_counter()
    obj = case.object()
    b = _backend(engine, obj, case.grasp, case.contact_model)
    try:
        f_static, f_lift = _analytic(case, b.config)
        nums: dict[str, Any] = {"analytic_n": f_lift, "analytic_static_n": f_static}
        if not _measurable(f_lift):
            return Record("lift", engine, case.describe(), None, nums,
                          f"analytic {f_lift:.3g} N: tolerance band not below MinGF's {mingf.START_N:g} N start")
        res = _mingf(b, obj.mass, f_lift)
    finally:
        b.close()
    sim = _value(res)
    tol = lift_tolerance_n(f_lift)
    nums.update(simulated_n=sim, tolerance_n=tol, status=res.status, trials=res.trials)
    if sim is None:
        return Record("lift", engine, case.describe(), False, nums, f"no simulated value: {_describe(res)}",
                      time.perf_counter() - t0)
    err = sim - f_lift
    nums.update(error_n=err, relative_error=err / f_lift)
    ok = abs(err) <= tol
    why = (f"simulated MinGF {sim:g} N vs analytic {f_lift:.3f} N (lift-corrected; static {f_static:.3f} N): "
           f"off by {err:+.3f} N, tolerance {tol:.3f} N")
    return Record("lift", engine, case.describe(), ok, nums, why, time.perf_counter() - t0)


def _moment_free_force(case: AnyCase, gravity_m_s2: float) -> float:
    """Analytic minimal force with the CoM moved horizontally onto the grasp centre (the contacts' centroid): what
    friction alone must carry, no gravity moment."""
    from advgrasp_xsim.metrics.lift import min_grip_force

    obj = case.object()
    c = resolve_contacts(obj.mesh, case.grasp)
    centre = c.points.mean(axis=0)
    com = np.array([centre[0], centre[1], obj.com[2]])
    cm = case.contact_model
    f, _ = min_grip_force(c.points, c.normals, com, obj.mass, np.array([0.0, 0.0, -gravity_m_s2]), cm.mu, cm.gamma)
    return float(f)


def coupled_min_force(case: AnyCase, gravity_m_s2: float) -> float:
    """The minimal grip force (N) if sliding and torsional friction shared one elliptic cone per contact,
    ||(f_t1, f_t2, (mu / gamma) tau)|| <= mu f_n (MuJoCo's condim-4 contact), instead of the analytic model's two
    separate bounds. A cvxpy problem (reference speed; only used to pick the cases where the two models agree)."""
    import cvxpy as cp

    from advgrasp_xsim.metrics.lift import gravity_wrench
    from advgrasp_xsim.metrics.wrench import contact_maps

    obj, cm = case.object(), case.contact_model
    c = resolve_contacts(obj.mesh, case.grasp)
    G = contact_maps(c.points, c.normals, obj.com)
    n = len(c.points)
    x = cp.Variable((n, 4))
    w = gravity_wrench(obj.mass, np.array([0.0, 0.0, -gravity_m_s2]))
    cons = [sum(G[i] @ x[i] for i in range(n)) == -w]
    for i in range(n):
        if cm.gamma > 0:
            cons.append(cp.norm(cp.hstack([x[i, 1], x[i, 2], (cm.mu / cm.gamma) * x[i, 3]])) <= cm.mu * x[i, 0])
        else:
            cons += [cp.norm(x[i, 1:3]) <= cm.mu * x[i, 0], x[i, 3] == 0]
    prob = cp.Problem(cp.Minimize(cp.max(x[:, 0])), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value) if prob.status in ("optimal", "optimal_inaccurate") else math.inf


def lift_bounds(engine: str, case: AnyCase) -> Record:
    """Any CoM: moment-free analytic force - tolerance <= simulated MinGF <= analytic force + tolerance."""
    t0 = time.perf_counter()
    obj = case.object()
    b = _backend(engine, obj, case.grasp, case.contact_model)
    try:
        _, f_lift = _analytic(case, b.config)
        f_free = _moment_free_force(case, lift_gravity(b.config))
        nums: dict[str, Any] = {"analytic_n": f_lift, "moment_free_n": f_free}
        if not _measurable(f_lift):
            return Record("lift-bounds", engine, case.describe(), None, nums, "analytic force not measurable")
        res = _mingf(b, obj.mass, f_lift)
    finally:
        b.close()
    sim = _value(res)
    nums.update(simulated_n=sim, status=res.status)
    if sim is None:
        return Record("lift-bounds", engine, case.describe(), False, nums, f"no simulated value: {_describe(res)}",
                      time.perf_counter() - t0)
    lo, hi = f_free - lift_tolerance_n(f_free), f_lift + lift_tolerance_n(f_lift)
    nums.update(lower_n=lo, upper_n=hi, relative_error=(sim - f_lift) / f_lift,
                within_tolerance=abs(sim - f_lift) <= lift_tolerance_n(f_lift))
    ok = lo <= sim <= hi
    return Record("lift-bounds", engine, case.describe(), ok, nums,
                  f"simulated MinGF {sim:g} N; allowed [{lo:.3f}, {hi:.3f}] N (moment-free {f_free:.3f} N, analytic "
                  f"{f_lift:.3f} N, both lift-corrected)", time.perf_counter() - t0)


# ------------------------------------------------------------------------------------- 2. order agreement
def _order(a: float, b: float) -> int:
    return (a > b) - (a < b)


def order_agreement(engine: str, first: AnyCase, second: AnyCase) -> Record:
    """Analytic minimal forces differ by > 25 %: simulated MinGF orders the grasps the same way, and LC and
    simulated MaxLM (at 50 N) order them the same way (LC high = MaxLM high)."""
    t0 = time.perf_counter()
    desc = f"A: {first.describe()}\n  B: {second.describe()}"
    obj = first.object()
    cm = first.contact_model
    ba = _backend(engine, obj, first.grasp, cm)
    bb = _backend(engine, obj, second.grasp, cm)
    try:
        cfg = ba.config
        fa, fb = (analytic_min_force(obj, c.grasp, cm, obj.mass, lift_gravity(cfg)) for c in (first, second))
        lca, lcb = (evaluate_grasp(obj, c.grasp, cm).lc for c in (first, second))
        nums: dict[str, Any] = {"analytic_a_n": fa, "analytic_b_n": fb, "lc_a": lca, "lc_b": lcb}
        if not (_measurable(fa) and _measurable(fb)):
            return Record("order", engine, desc, None, nums, "an analytic force is not measurable by MinGF")
        ratio = max(fa, fb) / min(fa, fb)
        nums["ratio"] = ratio
        if ratio <= ORDER_RATIO:
            return Record("order", engine, desc, None, nums, f"analytic forces differ by only {ratio:.3f}x")
        # Lift agreement allows each answer max(10 %, 0.5 N); below 5 N the 0.5 N floor makes two 25 % apart
        # answers overlap, so the order is only implied where the two tolerance bands are disjoint.
        if abs(fa - fb) <= lift_tolerance_n(fa) + lift_tolerance_n(fb):
            return Record("order", engine, desc, None, nums,
                          f"analytic forces {fa:.3f} and {fb:.3f} N: their lift-tolerance bands overlap")
        ra, rb = _mingf(ba, obj.mass, fa), _mingf(bb, obj.mass, fb)
        # MaxLM at 50 N: the analytic counterpart is 50 N / (lift-corrected force per kg)
        per_kg_a, per_kg_b = fa / obj.mass, fb / obj.mass
        ga, gb = maxlm.GRIP_N / per_kg_a, maxlm.GRIP_N / per_kg_b
        nums.update(analytic_maxlm_a_kg=ga, analytic_maxlm_b_kg=gb)
        la = lb = None
        if min(ga, gb) > maxlm.START_KG + maxlm.STEP_KG and max(ga, gb) < maxlm.CAP_KG:
            la = measure(ba, "maxlm", "fast", MetricOptions(), analytic=ga)
            lb = measure(bb, "maxlm", "fast", MetricOptions(), analytic=gb)
    finally:
        ba.close()
        bb.close()
    sa, sb = _value(ra), _value(rb)
    nums.update(simulated_a_n=sa, simulated_b_n=sb)
    problems = []
    if sa is None or sb is None:
        problems.append(f"MinGF has no value: A {_describe(ra)}, B {_describe(rb)}")
        mingf_ok = False
    else:
        mingf_ok = _order(sa, sb) == _order(fa, fb)
        if not mingf_ok:
            problems.append(f"MinGF order: simulated A {sa:g} N, B {sb:g} N vs analytic A {fa:.3f} N, B {fb:.3f} N")
    nums["mingf_order_ok"] = mingf_ok
    maxlm_ok = None
    if la is not None and lb is not None:
        ma, mb = _value(la), _value(lb)
        nums.update(simulated_maxlm_a_kg=ma, simulated_maxlm_b_kg=mb)
        if ma is None or mb is None:
            maxlm_ok = False
            problems.append(f"MaxLM has no value: A {_describe(la)}, B {_describe(lb)}")
        else:
            maxlm_ok = _order(ma, mb) == _order(lca, lcb)
            if not maxlm_ok:
                problems.append(f"LC/MaxLM order: LC A {lca:.4f}, B {lcb:.4f} vs MaxLM A {ma:g} kg, B {mb:g} kg")
    nums["maxlm_order_ok"] = maxlm_ok
    ok = mingf_ok and maxlm_ok is not False
    why = "; ".join(problems) if problems else (
        f"MinGF A {sa:g} N, B {sb:g} N (analytic {fa:.3f}, {fb:.3f} N)"
        + ("" if maxlm_ok is None else f"; MaxLM A {nums['simulated_maxlm_a_kg']:g} kg, "
                                       f"B {nums['simulated_maxlm_b_kg']:g} kg (LC {lca:.4f}, {lcb:.4f})"))
    return Record("order", engine, desc, ok, nums, why, time.perf_counter() - t0)


# ----------------------------------------------------------------------------------- 3. closure agreement
def swing_to_rest_deg(case: AnyCase) -> float:
    """Two fingers without torsion are a pivot: how far (degrees) the object must turn about the grasp axis until
    its CoM hangs straight below it (180 when the CoM is above the axis it falls over; 0 on the axis)."""
    obj = case.object()
    c = resolve_contacts(obj.mesh, case.grasp).points
    axis = (c[0] - c[1]) / np.linalg.norm(c[0] - c[1])
    r = obj.com - c.mean(axis=0)
    r = r - axis * float(r @ axis)  # the CoM's offset from the axis, in the plane normal to it
    if np.linalg.norm(r) < 1e-9:
        return 0.0
    down = np.array([0.0, 0.0, -1.0])
    down = down - axis * float(down @ axis)
    cosang = float(r @ down) / (np.linalg.norm(r) * np.linalg.norm(down))
    return float(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))))


def lift_capability_of(case: AnyCase) -> float:
    """Analytic LC of the case's grasp (0: no contact forces balance gravity)."""
    return evaluate_grasp(case.object(), case.grasp, case.contact_model).lc


def _bounds(obj: RigidObject, grasp: Grasp, cm: ContactModel, mass: float, gravity: float,
            dirs: np.ndarray) -> np.ndarray:
    c = resolve_contacts(obj.mesh, grasp)
    return max_disturbance(c.points, c.normals, obj.com, mass, np.array([0.0, 0.0, -gravity]), cm.mu, cm.gamma,
                           CLOSURE_GRIP_N, dirs)


def closure_agreement(engine: str, case: AnyCase) -> Record:
    """GS = 0: fails to hold at 50 N, or slips under a small pulse (20 % of the grip force) along some direction.
    Clear closure (GS > 1e-3): holds, along every direction, a pulse as large as the analytic static bound."""
    t0 = time.perf_counter()
    obj, gr, cm = case.object(), case.grasp, case.contact_model
    gs = evaluate_grasp(obj, gr, cm).gs
    b = _backend(engine, obj, gr, cm)
    dirs = fibonacci_sphere(CLOSURE_DIRECTIONS)
    try:
        g = b.config.gravity_m_s2
        bounds = _bounds(obj, gr, cm, obj.mass, g, dirs)
        nums: dict[str, Any] = {"gs": gs, "min_bound_n": float(bounds.min()), "grip_n": CLOSURE_GRIP_N}
        if 0.0 < gs <= CLEAR_GS:
            return Record("closure", engine, case.describe(), None, nums, f"GS {gs:.2g}: neither 0 nor clear")
        f_lift = analytic_min_force(obj, gr, cm, obj.mass, lift_gravity(b.config))
        nums["analytic_n"] = f_lift
        if gs > 0 and not f_lift < CLOSURE_GRIP_N:
            return Record("closure", engine, case.describe(), None, nums,
                          f"force closure, but lifting needs {f_lift:.3g} N, more than the {CLOSURE_GRIP_N:g} N grip")
        hold, snap = settled_hold(b, CLOSURE_GRIP_N, obj.mass)
        nums.update(hold=hold.outcome, hold_displacement_mm=None if hold.displacement_m is None
                    else hold.displacement_m * 1000, hold_rotation_deg=hold.rotation_deg)
        if not hold.valid:
            return Record("closure", engine, case.describe(), False, nums,
                          f"the undisturbed hold went bad: {hold.invalid_reasons[:1]}", time.perf_counter() - t0)
        if gs == 0.0:
            if not hold.held:
                return Record("closure", engine, case.describe(), True, nums,
                              f"no force closure (GS 0) and it fails to hold {obj.mass:g} kg at {CLOSURE_GRIP_N:g} N "
                              f"(moved {nums['hold_displacement_mm']:.1f} mm, turned {hold.rotation_deg:.1f} deg)",
                              time.perf_counter() - t0)
            small = SMALL_FORCE_FRACTION * CLOSURE_GRIP_N
            nums["small_force_n"] = small
            assert snap is not None
            order = np.argsort(bounds, kind="stable")  # the analytically weakest directions first
            worst = None
            for i in order:
                d = Disturbance(force_n=tuple(float(x) for x in small * dirs[i]), duration_s=b.config.pulse_s)
                r = run_disturbance(b, snap, d)
                if not r.valid:
                    nums["invalid"] = r.invalid_reasons[:1]
                    return Record("closure", engine, case.describe(), False, nums,
                                  f"a {small:g} N pulse made the run invalid: {r.invalid_reasons[:1]}",
                                  time.perf_counter() - t0)
                if r.slipped:
                    nums.update(slip_direction=dirs[i].round(3).tolist(), slip_bound_n=float(bounds[i]))
                    return Record("closure", engine, case.describe(), True, nums,
                                  f"no force closure (GS 0): holds at {CLOSURE_GRIP_N:g} N but slips under a "
                                  f"{small:g} N "
                                  f"pulse along {dirs[i].round(2).tolist()}", time.perf_counter() - t0)
                if worst is None or (r.displacement_m or 0) > worst[0]:
                    worst = (r.displacement_m or 0.0, r.rotation_deg, i)
            assert worst is not None  # at least one direction was tried
            nums.update(worst_pulse_displacement_mm=worst[0] * 1000, worst_pulse_rotation_deg=worst[1])
            return Record("closure", engine, case.describe(), False, nums,
                          f"no force closure (GS 0), yet it holds {obj.mass:g} kg at {CLOSURE_GRIP_N:g} N and a "
                          f"{small:g} N pulse in each of {len(dirs)} directions", time.perf_counter() - t0)
        # clear force closure
        if not hold.held:
            return Record("closure", engine, case.describe(), False, nums,
                          f"clear force closure (GS {gs:.3g}) and analytic {f_lift:.3g} N < {CLOSURE_GRIP_N:g} N, "
                          f"yet it does not hold", time.perf_counter() - t0)
        assert snap is not None
        slipped = []
        for i in np.argsort(bounds, kind="stable"):
            if bounds[i] <= 0:
                continue
            d = Disturbance(force_n=tuple(float(x) for x in bounds[i] * dirs[i]), duration_s=b.config.pulse_s)
            r = run_disturbance(b, snap, d)
            if not r.held:
                slipped.append((float(bounds[i]), dirs[i].round(2).tolist(), r.outcome,
                                r.invalid_reasons[:1] if not r.valid else (r.displacement_m, r.rotation_deg)))
        nums["pulses_not_held"] = len(slipped)
        if slipped:
            nums["first_not_held"] = slipped[0]
            return Record("closure", engine, case.describe(), False, nums,
                          f"clear force closure (GS {gs:.3g}) but {len(slipped)} of {len(dirs)} pulses at the analytic "
                          f"static bound were not held; first: {slipped[0]}", time.perf_counter() - t0)
        return Record("closure", engine, case.describe(), True, nums,
                      f"clear force closure (GS {gs:.3g}): held pulses at the analytic bound in all {len(dirs)} "
                      f"directions (smallest {bounds.min():.3g} N)", time.perf_counter() - t0)
    finally:
        b.close()


# ------------------------------------------------------------------------------------ 4. attack agreement
#: The short attack schedule (a few seconds): two annealing cycles of 175 proposals (t0 1000 -> 1e-5 at 0.9).
SHORT_ATTACK = {"method": "advgrasp", "cycles": 2, "alpha": 0.9}


#: The adversarial object's collision geometry in the engines: a fresh decomposition, the geometry this property
#: was stated and validated with. Under contact-exact geometry (backends/collision.py) the engines feel more
#: of what the attack did, and on some cases it makes the grasp easier in every engine (docs/AGREEMENT.md).
ATTACK_COLLISION = "coacd"


@lru_cache(maxsize=16)
def attacked(case: AnyCase, seed: int = 0, collision: str = ATTACK_COLLISION):
    """(AttackResult, adversarial RigidObject) of the case's grasp, cached: every engine uses the same one."""
    from advgrasp_xsim.attack.run import AttackParams, run_attack

    obj = case.object()
    params = AttackParams(seed=seed, **SHORT_ATTACK)
    result, mesh = run_attack(obj, case.grasp, params, case.contact_model)
    return result, obj.with_mesh(mesh, name=f"{obj.name} (adversarial)", deformed=collision == "contact-exact")


def attack_agreement(engine: str, case: AnyCase, seed: int = 0) -> Record:
    """An attack that lowers LC by more than 10 % does not make the grasp easier in simulation: the simulated
    MinGF on the adversarial object is not lower than on the original by more than the lift tolerance."""
    t0 = time.perf_counter()
    obj, gr, cm = case.object(), case.grasp, case.contact_model
    try:
        result, adv = attacked(case, seed)
    except UserError as err:
        return Record("attack", engine, case.describe(), None, {}, f"the attack did not run: {err}")
    nums: dict[str, Any] = {"lc_before": result.lc_before, "lc_after": result.lc_after,
                            "max_displacement_mm": result.deformation.max_displacement_m * 1000}
    if not result.lc_after < (1.0 - ATTACK_LC_MARGIN) * result.lc_before:
        return Record("attack", engine, case.describe(), None, nums, "the attack lowered LC by 10 % or less")
    b = _backend(engine, obj, gr, cm)
    cfg = b.config
    try:
        f_orig = analytic_min_force(obj, gr, cm, obj.mass, lift_gravity(cfg))
        nums["analytic_before_n"] = f_orig
        if not _measurable(f_orig):
            return Record("attack", engine, case.describe(), None, nums, "the original needs more than MinGF measures")
        r0 = _mingf(b, obj.mass, f_orig)
    finally:
        b.close()
    try:
        f_adv = analytic_min_force(adv, gr, cm, adv.mass, lift_gravity(cfg))
    except UserError:
        f_adv = math.inf
    nums["analytic_after_n"] = f_adv
    try:
        ba = _backend(engine, adv, gr, cm)
    except UserError as err:
        return Record("attack", engine, case.describe(), None, nums, f"the adversarial grasp cannot be built: {err}")
    try:
        r1 = _mingf(ba, adv.mass, f_adv if math.isfinite(f_adv) and f_adv < mingf.START_N else None)
    finally:
        ba.close()
    s0 = _value(r0)
    nums.update(simulated_before_n=s0, simulated_after=r1.display, status_after=r1.status)
    if s0 is None:
        return Record("attack", engine, case.describe(), False, nums, f"original: {_describe(r0)}",
                      time.perf_counter() - t0)
    tol = lift_tolerance_n(f_orig)
    nums["tolerance_n"] = tol
    if r1.status == "not_held_at_start":
        return Record("attack", engine, case.describe(), True, nums,
                      f"MinGF {s0:g} N before, more than {mingf.START_N:g} N after", time.perf_counter() - t0)
    s1 = _value(r1)
    if s1 is None:
        return Record("attack", engine, case.describe(), False, nums, f"adversarial: {_describe(r1)}",
                      time.perf_counter() - t0)
    nums["simulated_after_n"] = s1
    nums["change_n"] = s1 - s0
    ok = s1 >= s0 - tol
    return Record("attack", engine, case.describe(), ok, nums,
                  f"MinGF {s0:g} N before, {s1:g} N after (LC {result.lc_before:.4f} -> {result.lc_after:.4f}); "
                  f"allowed drop {tol:.3f} N", time.perf_counter() - t0)
