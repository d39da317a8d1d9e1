"""The per-point problem of the clearance ceiling: distances, gradients and the end
effector at q, a bound-respecting IK projection, and the epigraph NLP solved by SLSQP."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from scipy.optimize import minimize

SLSQP_MAXITER = 200


class Problem:
    """Distances, gradients, EE position and Jacobian at q, cached for the last q."""

    def __init__(
        self, model: mujoco.MjModel, arm_geoms: Sequence[int], obstacle_geoms: Sequence[int], site_id: int, cap: float
    ):
        if model.nq != model.nv:
            raise ValueError("clearance_ceiling needs hinge/slide joints only (nq == nv)")
        self.model = model
        self.data = mujoco.MjData(model)
        self.site_id = int(site_id)
        self.cap = float(cap)
        self.nv = int(model.nv)
        pairs = [(int(a), int(o)) for o in obstacle_geoms for a in arm_geoms]
        self.pairs = pairs
        self.bodies = [int(model.geom_bodyid[a]) for a, _ in pairs]
        self.npairs = len(pairs)
        self._key: bytes | None = None
        self._out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] = (np.zeros(0),) * 4
        self._fromto = np.zeros(6)
        self._jac = np.zeros((3, self.nv))

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._key:
            return self._out
        model, data = self.model, self.data
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # cdof, needed by mj_jac
        dist = np.full(self.npairs, self.cap)
        grad = np.zeros((self.npairs, self.nv))
        fromto, jac, cap = self._fromto, self._jac, self.cap
        for k, (a, o) in enumerate(self.pairs):
            d = mujoco.mj_geomDistance(model, data, a, o, cap, fromto)
            if d >= cap - 1e-12:
                continue
            dist[k] = d
            if self.bodies[k] == 0:
                continue  # a fixed arm geom: constant distance
            n = fromto[3:] - fromto[:3]
            norm = float(np.sqrt(n @ n))
            if norm < 1e-12:
                continue  # touching exactly: no direction
            n *= (-1.0 if d >= 0 else 1.0) / norm
            mujoco.mj_jac(model, data, jac, None, fromto[:3], self.bodies[k])
            grad[k] = n @ jac
        p = np.zeros(3)
        jp = np.zeros((3, self.nv))
        if self.site_id >= 0:
            p[:] = data.site_xpos[self.site_id]
            mujoco.mj_jacSite(model, data, jp, None, self.site_id)
        self._out = (dist, grad, p, jp)
        self._key = key
        return self._out

    def site(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EE position and Jacobian only (no distances), for the IK projection; leaves
        ``data`` at q (``evaluate``'s cache does not depend on ``data``)."""
        model, data = self.model, self.data
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        jp = np.zeros((3, self.nv))
        mujoco.mj_jacSite(model, data, jp, None, self.site_id)
        return data.site_xpos[self.site_id].copy(), jp

    def clearance(self, q: np.ndarray) -> float:
        dist = self.evaluate(q)[0]
        return float(dist.min()) if dist.size else self.cap


def joint_bounds(model: mujoco.MjModel, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper) for the optimiser (+-inf where unlimited) and finite sampling boxes."""
    lo = np.full(model.nq, -np.inf)
    hi = np.full(model.nq, np.inf)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ValueError("clearance_ceiling needs hinge/slide joints only")
        adr = model.jnt_qposadr[j]
        if model.jnt_limited[j]:
            lo[adr], hi[adr] = model.jnt_range[j]
    slo = np.where(np.isfinite(lo), lo, q_ref - np.pi)
    shi = np.where(np.isfinite(hi), hi, q_ref + np.pi)
    return lo, hi, slo, shi


def project(
    problem: Problem,
    q: np.ndarray,
    point: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    iters: int = 100,
    tol: float = 1e-10,
) -> tuple[np.ndarray, float]:
    """Bound-respecting damped least-squares IK: move q onto ``point``; (q, residual)."""
    q = np.clip(q, lo, hi)
    err = np.inf
    for _ in range(iters):
        p, jp = problem.site(q)
        e = point - p
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        lam2 = 1e-6 if err < 1e-3 else 1e-3
        free = np.ones(q.size, dtype=bool)
        for _inner in range(3):  # freeze joints pushed against their bounds
            j = jp[:, free]
            dq = np.zeros(q.size)
            dq[free] = j.T @ np.linalg.solve(j @ j.T + lam2 * np.eye(3), e)
            blocked = ((q <= lo + 1e-12) & (dq < 0)) | ((q >= hi - 1e-12) & (dq > 0))
            if not blocked.any():
                break
            free &= ~blocked
            if not free.any():
                break
        step = float(np.linalg.norm(dq))
        if step > 0.5:
            dq *= 0.5 / step
        q = np.clip(q + dq, lo, hi)
    else:
        err = float(np.linalg.norm(point - problem.site(q)[0]))
    return q, err


def solve(
    problem: Problem, q0: np.ndarray, point: np.ndarray, lo: np.ndarray, hi: np.ndarray, ftol: float
) -> tuple[np.ndarray, bool]:
    """The epigraph SLSQP from q0: (q, success)."""
    nv = problem.nv
    if problem.npairs == 0:
        return q0, True

    def fun(x: np.ndarray) -> float:
        return float(-x[-1])

    def fun_jac(x: np.ndarray) -> np.ndarray:
        g = np.zeros(nv + 1)
        g[-1] = -1.0
        return g

    def ineq(x: np.ndarray) -> np.ndarray:
        return problem.evaluate(x[:nv])[0] - x[-1]

    def ineq_jac(x: np.ndarray) -> np.ndarray:
        _, grad, _, _ = problem.evaluate(x[:nv])
        return np.hstack([grad, -np.ones((problem.npairs, 1))])

    def eq(x: np.ndarray) -> np.ndarray:
        return problem.evaluate(x[:nv])[2] - point

    def eq_jac(x: np.ndarray) -> np.ndarray:
        return np.hstack([problem.evaluate(x[:nv])[3], np.zeros((3, 1))])

    x0 = np.append(q0, min(problem.clearance(q0), problem.cap))
    bounds = [(None if not np.isfinite(l) else l, None if not np.isfinite(h) else h) for l, h in zip(lo, hi)]
    bounds.append((None, problem.cap))
    res = minimize(
        fun,
        x0,
        jac=fun_jac,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": ineq, "jac": ineq_jac}, {"type": "eq", "fun": eq, "jac": eq_jac}],
        options={"maxiter": SLSQP_MAXITER, "ftol": ftol},
    )
    q = np.clip(res.x[:nv], lo, hi)
    if not np.all(np.isfinite(q)):
        return q0, False
    return q, bool(res.success)


def max_reach(model: mujoco.MjModel, site_id: int) -> tuple[np.ndarray, float] | None:
    """(anchor, radius): the site never gets farther than radius from anchor, or None.

    Anchor: the first moving joint's anchor at qpos0; radius: the sum of the body offsets
    down the chain to the site (valid for hinge chains; None if slides are present)."""
    if np.any(model.jnt_type == int(mujoco.mjtJoint.mjJNT_SLIDE)):
        return None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    body = int(model.site_bodyid[site_id])
    chain = []
    while body > 0:
        chain.append(body)
        body = int(model.body_parentid[body])
    chain.reverse()
    roots = [b for b in chain if model.body_jntnum[b] > 0]
    if not roots:
        return None
    root = roots[0]
    anchor = data.xanchor[model.body_jntadr[root]].copy()
    # |anchor -> root origin| + the offsets of the bodies below it + the site's offset
    radius = float(np.linalg.norm(data.xpos[root] - anchor))
    for b in chain[chain.index(root) + 1 :]:
        radius += float(np.linalg.norm(model.body_pos[b]))
    radius += float(np.linalg.norm(model.site_pos[site_id]))
    return anchor, radius
