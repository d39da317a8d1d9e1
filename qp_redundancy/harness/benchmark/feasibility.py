"""Controller-free "feasibility ceiling" of an end-effector path among obstacles.

For every path point p_k this module estimates

    c_k = max_q  min_{i in arm, j in obstacles} d_ij(q)
          s.t.   p_ee(q) = p_k          (position only, orientation free)
                 q_lo <= q <= q_hi      (the model's joint ranges, where limited)

with d_ij the signed distance MuJoCo's ``mj_geomDistance`` returns (negative: penetration
depth), clipped at ``cap_m`` (pairs farther apart than the cut-off count as ``cap_m``). The
scene's ceiling is min_k c_k: no controller that keeps the end effector on the path can keep
a larger clearance along the whole path (up to the optimiser's locality, see below).

Method -- a LOCAL optimiser with many starts, so every value is a lower bound on the true
per-point maximum (attained by the returned configuration), found, not proven, maximal:

* Local solve. Each point is an epigraph NLP in x = (q, t): maximise t subject to
  d_ij(q) >= t for every arm/obstacle pair, p_ee(q) = p_k, the joint bounds and t <= cap_m,
  solved by SciPy's SLSQP with analytic gradients: grad d_ij = -n^T J(p1) (n the unit vector
  between the closest points, p1 the closest point on the arm geom, J its translational
  Jacobian from ``mj_jac``; the sign flips in penetration, as in
  ``qp_redundancy.kinematics``) and the site Jacobian from ``mj_jacSite``. Every start is
  first moved onto the point by a bound-respecting damped least-squares IK, and every
  result is polished back onto it (Gauss-Newton, |p_ee - p_k| ~ 1e-12 m) and its
  clearance re-evaluated there: the reported value is that of a configuration on the point
  (to ``ee_tolerance_m``) and inside the ranges.
* Forward sweep (continuation): point k is solved from the ``starts // 2`` best distinct
  local optima ("branches") of point k-1 (``q_start`` for the first point) plus random
  starts up to ``starts`` solves.
* Backward sweep: point k is re-solved from the branches of point k+1.
* Refinement of the worst point: the landscape is multimodal (on the reference scene the
  end-point optimum is an "elbow low" posture with joints 2 and 4 near their limits that
  about 5-10 % of random starts find), and only the argmin matters for the ceiling. So the
  current argmin point is re-solved first from every archived arm shape (distinct postures
  met anywhere on the path, whatever their value), then from random starts in batches of
  ``starts`` until it has had ``refine_starts`` of them; every improvement is continued
  along the path to the neighbours while it helps, and the loop moves to the new argmin.
* Random starts: hinges whose range spans a full turn are drawn uniformly over one turn
  around the range centre, the other joints from an arcsine (Beta(1/2, 1/2)) law on their
  range, which favours the near-limit postures that often win; every fourth refinement
  start is instead a Gaussian perturbation (0.5 rad) of the point's best.

Reachability: a point where no start gets the end effector within ``ee_tolerance_m`` of it is
flagged ``reachable[k] = False`` and gets c_k = -inf (the max over an empty feasible set), so
the ceiling is -inf whenever some point is unreachable; ``q_best[k]`` then holds the closest
configuration found and ``ee_error_m[k]`` its distance. Unreachability is also only local
evidence (no start reached it), except when the point lies beyond the chain's total length
from the first moving joint, which is certain. Every loop is bounded: no hanging.

Deterministic for a given ``seed`` (NumPy ``default_rng(seed)``, SLSQP is deterministic).
Requires a model whose joints are all hinges or slides (nq == nv).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .ceiling_nlp import Problem, joint_bounds, max_reach, project, solve

__all__ = ["CeilingResult", "clearance", "clearance_ceiling"]

_PERTURB_SIGMA = 0.5  # rad, perturbed starts
_REFINE = 8  # default refine_starts = _REFINE * starts
_ARCHIVE = 40  # at most this many distinct arm shapes are archived
_SHAPE_TOL = 0.03  # m: shapes whose moving-body origins all lie this close are alike
_KEEP = 0.5  # a fraction ``_KEEP * starts`` of the forward starts continue branches


@dataclass(frozen=True)
class CeilingResult:
    """Outcome of :func:`clearance_ceiling` for points p_0 .. p_{n-1}.

    Attributes:
        ceiling_m: min over the points of ``per_point_m`` (-inf if any point is unreachable).
        per_point_m: (n,) best clearance found at each point (m, capped at ``cap_m``;
            -inf where unreachable).
        q_best: (n, nq) the configuration attaining ``per_point_m`` (for unreachable points:
            the configuration closest to the point that was found).
        converged: (n,) the best start's SLSQP reported success and its polished
            configuration is on the point.
        confirmed: (n,) at least two distinct configurations (not 2 pi copies) reach the
            best value within ``tolerance_m``, or it is the cap (weak evidence of a global
            maximum; False does not mean it is wrong).
        reachable: (n,) the end effector was put on the point within ``ee_tolerance_m``.
        ee_error_m: (n,) |p_ee(q_best) - p_k|.
        argmin_point: index of the point attaining the ceiling.
        solves: number of local solves (IK projection + SLSQP + polish) spent.
        elapsed_s: wall time of the call.
        notes: human-readable remarks (unreachable points, unconverged solves ...).
    """

    ceiling_m: float
    per_point_m: np.ndarray
    q_best: np.ndarray
    converged: np.ndarray
    confirmed: np.ndarray
    reachable: np.ndarray
    ee_error_m: np.ndarray
    argmin_point: int
    solves: int
    elapsed_s: float
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def all_reachable(self) -> bool:
        return bool(np.all(self.reachable))

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))


def clearance(
    model: mujoco.MjModel, arm_geoms: Sequence[int], obstacle_geoms: Sequence[int], q: np.ndarray, cap_m: float = 0.5
) -> float:
    """Min over arm/obstacle pairs of the signed distance at q (capped at ``cap_m``)."""
    problem = Problem(model, arm_geoms, obstacle_geoms, -1, cap_m)
    return problem.clearance(np.asarray(q, dtype=float))


def clearance_ceiling(
    model: mujoco.MjModel,
    arm_geoms: Sequence[int],
    obstacle_geoms: Sequence[int],
    site_id: int,
    points: np.ndarray,
    q_start: np.ndarray,
    *,
    starts: int = 4,
    seed: int = 0,
    cap_m: float = 0.5,
    tolerance_m: float = 1e-4,
    ee_tolerance_m: float = 1e-6,
    refine_starts: int | None = None,
    backward_sweep: bool = True,
) -> CeilingResult:
    """Largest arm-obstacle clearance reachable with the end effector on each of ``points``.

    Args:
        model: compiled MuJoCo model (hinge/slide joints; obstacles may have been moved in
            it -- keep ``geom_rbound``/``geom_aabb`` consistent). It is only read.
        arm_geoms: the arm's geom ids.
        obstacle_geoms: the obstacles' geom ids; clearance = min over all (arm, obstacle) pairs.
        site_id: the end-effector site.
        points: (n, 3) path points, world frame, swept in this order (continuation).
        q_start: (nq,) configuration the first point starts from (clipped into range).
        starts: solves per point in the forward sweep (>= 1): up to ``starts // 2``
            continued branches of the previous point, the rest random starts.
        seed: seed of the random starts; equal seeds give equal results.
        cap_m: distance cut-off; farther pairs count as ``cap_m`` (so ``per_point_m <= cap_m``).
        tolerance_m: clearance accuracy: SLSQP's ftol is ``tolerance_m / 100``; the
            refinement stops improving a point by less than this; starts within it of the
            best count as agreeing (``confirmed``).
        ee_tolerance_m: a point counts as reached when |p_ee - p| <= this.
        refine_starts: extra random starts the worst point receives before the search stops
            (default ``8 * starts``; 0 disables the refinement).
        backward_sweep: re-solve every point from its successor's branches as well.

    Returns:
        A :class:`CeilingResult` (see its docstring; unreachable points give -inf).
    """
    t0 = time.perf_counter()
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError("points must have shape (n, 3), n >= 1")
    if starts < 1:
        raise ValueError("starts must be >= 1")
    n = len(points)
    refine_starts = _REFINE * starts if refine_starts is None else int(refine_starts)
    problem = Problem(model, arm_geoms, obstacle_geoms, site_id, cap_m)
    q_start = np.asarray(q_start, dtype=float).reshape(model.nq)
    lo, hi, slo, shi = joint_bounds(model, q_start)
    rng = np.random.default_rng(seed)
    ftol = max(tolerance_m * 1e-2, 1e-12)
    reach = max_reach(model, site_id)
    hinge = np.zeros(model.nq, dtype=bool)
    for j in range(model.njnt):
        hinge[model.jnt_qposadr[j]] = int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
    notes: list[str] = []

    per_point = np.full(n, -np.inf)
    q_best = np.zeros((n, model.nq))
    converged = np.zeros(n, dtype=bool)
    reachable = np.zeros(n, dtype=bool)
    ee_error = np.full(n, np.inf)
    keep = max(1, int(starts * _KEEP))  # branches (distinct local optima) carried from point to point
    pools: list[list[tuple[float, np.ndarray]]] = [[] for _ in range(n)]
    values: list[list[tuple[float, np.ndarray]]] = [[] for _ in range(n)]
    solves = 0

    def finish(q: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Polish q onto the point; (q, clearance, ee error)."""
        q, err = project(problem, q, point, lo, hi, iters=20, tol=1e-12)
        return q, problem.clearance(q), err

    def run(k: int, candidates: list[np.ndarray]) -> list[tuple[float, float, bool, np.ndarray]]:
        """Solve point k from each candidate: [(clearance or -inf, ee error, success, q)]."""
        nonlocal solves
        point = points[k]
        out = []
        solves += len(candidates)
        for q0 in candidates:
            q0, _ = project(problem, q0, point, lo, hi)
            q, ok = solve(problem, q0, point, lo, hi, ftol)
            q, c, err = finish(q, point)
            if err > ee_tolerance_m:  # SLSQP failed: fall back to the IK start if better
                q1, c1, err1 = finish(q0, point)
                if err1 < err:
                    q, c, err, ok = q1, c1, err1, False
            out.append((c if err <= ee_tolerance_m else -np.inf, err, ok and err <= ee_tolerance_m, q))
        return out

    def same_branch(qa: np.ndarray, qb: np.ndarray) -> bool:
        diff = qa - qb
        diff[hinge] = (diff[hinge] + np.pi) % (2 * np.pi) - np.pi  # q and q + 2 pi alike
        return float(np.max(np.abs(diff))) < 1e-3

    archive: list[tuple[int, np.ndarray, np.ndarray]] = []  # (point, body positions, q)
    moving = np.flatnonzero(model.body_jntnum > 0)

    def remember(k: int, q: np.ndarray) -> None:
        """Archive q if its arm shape (moving body origins) is new, whatever its value."""
        problem.site(q)
        shape = problem.data.xpos[moving].ravel().copy()
        if len(archive) < _ARCHIVE and all(np.max(np.abs(shape - s)) > _SHAPE_TOL for _, s, _ in archive):
            archive.append((k, shape, q.copy()))

    def adopt(k: int, outcomes: list[tuple[float, float, bool, np.ndarray]]) -> float:
        """Record the outcomes of point k (best value, closest miss, branch pool); returns
        the improvement of the best value (inf on the first reachable outcome)."""
        before = per_point[k]
        for c, err, ok, q in outcomes:
            if c == -np.inf:
                if not reachable[k] and err < ee_error[k]:
                    q_best[k], ee_error[k] = q, err  # closest configuration so far
                continue
            remember(k, q)
            values[k].append((c, q))
            if c > per_point[k]:
                per_point[k], q_best[k], ee_error[k], converged[k] = c, q, err, ok
                reachable[k] = True
            if not any(same_branch(q, p) for _, p in pools[k]):
                pools[k].append((c, q))
        pools[k].sort(key=lambda cq: -cq[0])
        del pools[k][keep:]
        return float(per_point[k] - before) if per_point[k] > -np.inf else 0.0

    periodic = np.isfinite(lo) & np.isfinite(hi) & (hi - lo >= 2 * np.pi - 1e-9) & hinge
    periodic |= hinge & ~(np.isfinite(lo) & np.isfinite(hi))
    bounded = np.isfinite(lo) & np.isfinite(hi)
    centre = np.where(bounded, 0.5 * (np.where(bounded, lo, 0.0) + np.where(bounded, hi, 0.0)), q_start)

    def draw() -> np.ndarray:
        """A random configuration: hinges spanning a full turn uniform over one turn around
        their range's centre, other joints arcsine-distributed in their (sampling) range
        (more mass near the limits, where the best postures often sit)."""
        q = slo + (shi - slo) * rng.beta(0.5, 0.5, model.nq)
        q[periodic] = centre[periodic] + rng.uniform(-np.pi, np.pi, int(periodic.sum()))
        return np.clip(q, lo, hi)

    def random_starts(k: int, count: int) -> list[np.ndarray]:
        """Random draws; every fourth a wide perturbation of the point's best instead."""
        out = []
        for s in range(count):
            if s % 4 == 3 and reachable[k]:
                out.append(np.clip(q_best[k] + rng.normal(0.0, _PERTURB_SIGMA, model.nq), lo, hi))
            else:
                out.append(draw())
        return out

    certainly_far = np.zeros(n, dtype=bool)
    if reach is not None:
        anchor, radius = reach
        certainly_far = np.linalg.norm(points - anchor, axis=1) > radius + 1e-9

    # 1. Forward sweep: the branches of the previous point plus fresh random starts.
    previous = [np.clip(q_start, lo, hi)]
    for k in range(n):
        candidates = [q.copy() for q in previous[:keep]]
        if certainly_far[k]:
            adopt(k, run(k, candidates[:1]))  # nothing to gain: just the closest configuration
            continue
        adopt(k, run(k, candidates))
        adopt(k, run(k, random_starts(k, starts - len(candidates))))
        previous = [q for _, q in pools[k]] or [q_best[k].copy()]

    def propagate(k: int) -> None:
        """Continue point k's best configuration to its neighbours while that helps."""
        for step in (1, -1):
            j = k + step
            while 0 <= j < n and not certainly_far[j]:
                if adopt(j, run(j, [q_best[j - step].copy()])) <= tolerance_m:
                    break
                j += step

    # 2. Backward sweep: every point also continues its successor's branches.
    if backward_sweep and n > 1:
        for k in range(n - 2, -1, -1):
            if certainly_far[k] or not pools[k + 1]:
                continue
            adopt(k, run(k, [q.copy() for _, q in pools[k + 1]]))

    # 3. Refinement: the worst reachable point gets random starts in batches until it has
    #    had ``refine_starts`` of them; every improvement is propagated along the path.
    refined = np.zeros(n, dtype=int)
    seeded = np.zeros(n, dtype=bool)
    batch = max(1, starts)
    for _round in range(n * (refine_starts // batch + 2) + 1):  # bound; normally exits early
        if refine_starts <= 0 or not reachable.any():
            break
        k = int(np.argmin(np.where(reachable, per_point, np.inf)))
        if refined[k] >= refine_starts or per_point[k] >= cap_m - 1e-12:
            break
        if not seeded[k]:
            # first visit: every archived arm shape found at other points, nearest first
            seeded[k] = True
            library = [q.copy() for j, _, q in sorted(archive, key=lambda e: abs(e[0] - k)) if j != k]
            if library and adopt(k, run(k, library)) > tolerance_m:
                propagate(k)
            continue
        count = min(batch, refine_starts - refined[k])
        refined[k] += count
        if adopt(k, run(k, random_starts(k, count))) > tolerance_m:
            propagate(k)

    def agreeing(k: int) -> int:
        """Distinct configurations found within ``tolerance_m`` of point k's best."""
        found: list[np.ndarray] = []
        for c, q in values[k]:
            if c >= per_point[k] - tolerance_m and not any(same_branch(q, p) for p in found):
                found.append(q)
        return len(found)

    confirmed = np.array(
        [bool(reachable[k]) and (per_point[k] >= cap_m - 1e-12 or agreeing(k) >= 2) for k in range(n)], dtype=bool
    )
    for k in map(int, np.flatnonzero(~reachable)):
        why = "beyond the chain's reach (certain)" if certainly_far[k] else "no start reached it (local evidence)"
        notes.append(
            f"point {k} {points[k].round(4).tolist()} unreachable: {why}; closest |p_ee - p| = {ee_error[k]:.4g} m"
        )
    bad = np.flatnonzero(reachable & ~converged)
    if bad.size:
        notes.append(f"SLSQP did not report success at points {bad.tolist()} (values still feasible)")
    argmin = int(np.argmin(per_point))
    return CeilingResult(
        float(per_point[argmin]),
        per_point,
        q_best,
        converged,
        confirmed,
        reachable,
        ee_error,
        argmin,
        solves,
        time.perf_counter() - t0,
        tuple(notes),
    )
