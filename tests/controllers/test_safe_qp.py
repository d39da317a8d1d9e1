"""The safe QP: hard rows that zero velocity always meets, no infeasible solve at random
states, fallbacks that still track as closely as the rows allow, and precision on the
report's scene."""

from __future__ import annotations

from collections.abc import Callable

import mink
import mujoco
import numpy as np
import pytest
import qpsolvers

from qp_redundancy.control.clearance import SoftMin
from qp_redundancy.control.controllers import PreviewQpController, SafeQpController
from qp_redundancy.control.controllers.hard_rows import HardRows
from qp_redundancy.control.limits import VelocityDamperLimit
from qp_redundancy.control.pairs import PairSet, lever_bound_m, measure_pairs
from qp_redundancy.control.paths import waypoint_path
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from qp_redundancy.control.trajectory import Sample
from qp_redundancy.errors import ConfigError
from qp_redundancy.harness.metrics import compute_metrics, tick_series
from tests.helpers import DT, SCENE, assert_limits_hold_every_tick, report_trajectory, run_controller

RNG_SEED = 20240611
STATES = 60


def random_state(rng: np.random.Generator, scene: Scene) -> tuple[np.ndarray, Sample]:
    """A random configuration inside the joint ranges, obstacles moved so that some pairs lie
    inside the safety margin or in penetration, and a random (often unreachable) reference."""
    lower = np.maximum(scene.joint_lower, -np.pi)
    upper = np.minimum(scene.joint_upper, np.pi)
    q = rng.uniform(lower, upper)
    for name in scene.obstacle_ids:
        scene.move_obstacle(name, np.r_[rng.uniform([0.1, -0.4], [0.6, 0.4]), 0.4])
    reference = Sample(rng.uniform([0.2, -0.5, 0.0], [0.8, 0.5, 0.6]), rng.normal(size=3) * 0.3, rng.normal(size=3))
    return q, reference


def rows_at(controller: SafeQpController, q: np.ndarray) -> HardRows:
    controller.kinematics.update(q)
    return controller.hard_rows(measure_pairs(controller.kinematics, 1.0))


def test_zero_velocity_meets_every_hard_row_inside_and_outside_the_margin() -> None:
    rng = np.random.default_rng(RNG_SEED)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.reset(scene, scene.q0)
    inside = outside = 0
    for _ in range(STATES * 3):
        q, _ = random_state(rng, scene)
        rows = rows_at(controller, q)
        pairs = measure_pairs(controller.kinematics, controller.params.detection_distance)
        inside += int(np.any(pairs.distances < controller.params.safety_distance))
        outside += int(np.any(pairs.distances >= controller.params.safety_distance))
        assert rows.violation(np.zeros(scene.nv)) <= 0.0
        assert np.all(rows.h >= 0.0)
    assert inside > 10 and outside > 10  # both cases were exercised


def state_near_an_obstacle(
    controller: SafeQpController,
    scene: Scene,
    rng: np.random.Generator,
    distance: Callable[[], float],
    penetration: bool = False,
) -> tuple[np.ndarray, PairSet] | None:
    """A random state whose closest pair's obstacle is slid along the pair's normal to
    ``distance()`` (m), after one tick of the controller there (its reach and lever), and
    the pairs measured then; None when a pair penetrates (unless ``penetration``)."""
    q, reference = random_state(rng, scene)
    controller.kinematics.update(q)
    pairs = measure_pairs(controller.kinematics, 1.0)
    if not len(pairs) or pairs.distances.min() <= 0:
        return None
    closest = int(np.argmin(pairs.distances))
    arm, obstacle = pairs.geoms[closest].tolist()
    fromto = np.empty(6)
    mujoco.mj_geomDistance(scene.model, controller.kinematics.data, arm, obstacle, 1.0, fromto)
    normal = (fromto[:3] - fromto[3:]) / np.linalg.norm(fromto[:3] - fromto[3:])
    name = next(n for n, g in scene.obstacle_ids.items() if g == obstacle)
    scene.move_obstacle(name, scene.obstacle_position(name) + (pairs.distances[closest] - distance()) * normal)
    controller(State(0, 0.0, q), reference)
    pairs = measure_pairs(controller.kinematics, 1.0)
    if not len(pairs) or (pairs.distances.min() <= 0 and not penetration):
        return None
    return q, pairs


def test_exact_check_keeps_every_pair_above_its_floor_less_only_a_second_order_allowance() -> None:
    """Whatever step the rows let through, the command keeps every pair at
    d(q + dq) >= max(min(d(q), d_s / 2) - L |dq|_1^2 / 2, f(d(q))), f(d) = d_s / 4 (d_s / 4 or
    beyond) or d - |d| / 2, on its exact distance. Random states with the closest pair placed at 0.5
    to 15 mm (inside and outside the margin), and steps driven straight at the obstacle by two
    to six times that distance (the rows' linear model bypassed)."""
    rng = np.random.default_rng(RNG_SEED + 1)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.reset(scene, scene.q0)
    floor, hard = 0.5 * controller.params.safety_distance, 0.25 * controller.params.safety_distance
    data = mujoco.MjData(scene.model)
    fromto = np.empty(6)
    checked = cut_below_floor = 0
    for _ in range(STATES * 4):
        placed = state_near_an_obstacle(controller, scene, rng, lambda: rng.uniform(0.0005, 0.015))
        if placed is None:
            continue
        q, pairs = placed
        closest = int(np.argmin(pairs.distances))
        gradient = pairs.gradients[closest]
        if gradient @ gradient < 1e-6:  # a pair the joints barely move (the base)
            continue
        dq = -gradient / (gradient @ gradient) * pairs.distances[closest] * rng.uniform(2.0, 6.0)
        step = controller.exact_safe_step(q, dq, pairs)
        data.qpos[:] = q + step
        mujoco.mj_kinematics(scene.model, data)
        allowance = 0.5 * controller.exact_check.lever_m * float(np.abs(step).sum()) ** 2
        for (arm, obstacle), before in zip(pairs.geoms.tolist(), pairs.distances.tolist()):
            after = mujoco.mj_geomDistance(scene.model, data, arm, obstacle, 1.0, fromto)
            lowest = hard if before >= hard else before - 0.5 * abs(before)
            assert after >= max(min(before, floor) - allowance, lowest) - 1e-12, (before, after)
        if step.any():  # the step before the last halving broke the requirement
            data.qpos[:] = q + 2 * step
            mujoco.mj_kinematics(scene.model, data)
            arm, obstacle = pairs.geoms[closest].tolist()
            cut_below_floor += int(mujoco.mj_geomDistance(scene.model, data, arm, obstacle, 1.0, fromto) < floor)
        checked += 1
    assert checked > 30 and cut_below_floor > 10  # the check really bound


def test_a_pair_in_penetration_may_leave_and_goes_at_most_half_its_depth_deeper() -> None:
    """An obstacle pushed into the arm (d < 0, as a moving obstacle can): a step that takes
    the pair out by less than half its depth is let through whole (a floor of d / 2 cut every
    such step to nothing and froze the arm inside the obstacle), and a step driven deeper
    keeps every pair at max(d - L |dq|_1^2 / 2, 3 d / 2)."""
    rng = np.random.default_rng(RNG_SEED + 4)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.reset(scene, scene.q0)
    data = mujoco.MjData(scene.model)
    fromto = np.empty(6)
    left = deeper = 0
    for _ in range(STATES * 4):
        placed = state_near_an_obstacle(controller, scene, rng, lambda: rng.uniform(-0.02, -0.002), penetration=True)
        if placed is None:
            continue
        q, pairs = placed
        closest = int(np.argmin(pairs.distances))
        depth, gradient = -pairs.distances[closest], pairs.gradients[closest]
        if depth <= 0 or gradient @ gradient < 1e-2:  # not in penetration, or a pair the joints barely move
            continue
        outward = gradient / (gradient @ gradient) * depth * rng.uniform(0.1, 0.4)
        for dq, sign in ((outward, 1.0), (-4.0 * outward, -1.0)):
            step = controller.exact_safe_step(q, dq, pairs)
            data.qpos[:] = q + step
            mujoco.mj_kinematics(scene.model, data)
            allowance = 0.5 * controller.exact_check.lever_m * float(np.abs(step).sum()) ** 2
            for (arm, obstacle), before in zip(pairs.geoms.tolist(), pairs.distances.tolist()):
                if before < 0:
                    after = mujoco.mj_geomDistance(scene.model, data, arm, obstacle, 1.0, fromto)
                    assert after >= max(before - allowance, 1.5 * before) - 1e-12, (before, after)
            if sign > 0:
                arm, obstacle = pairs.geoms[closest].tolist()
                out = mujoco.mj_geomDistance(scene.model, data, arm, obstacle, 1.0, fromto)
                left += int(step.any() and out > -depth)
            else:
                deeper += 1
    assert left > 20 and deeper > 20, (left, deeper)


def test_a_point_to_hold_has_no_posture_map_and_no_failed_solve() -> None:
    """PA = PB (a line of no length: hold a point) has nothing to tabulate along; it once
    gave a map of NaN and a failed solve on every tick."""
    from qp_redundancy.control.trajectory import LineTrajectory

    point = [0.617, 0.05, 0.199]
    trajectory = LineTrajectory.for_periods(point, point, 1, 0.3, 0.1)
    controller = SafeQpController(DT)
    log = run_controller(controller, trajectory=trajectory)
    assert controller.posture_map is None
    assert not controller.events
    assert np.linalg.norm(log.error, axis=1)[-1] < 1e-6


def test_the_posture_map_is_not_built_when_an_obstacle_moves() -> None:
    """The map is solved for the obstacles where they stand at reset: with a motion law on
    any (the loop lists it in obstacle_velocities, even at rest), none is built."""
    scene = Scene.load(SCENE)
    for moving, expected in ((False, True), (True, False)):
        scene.obstacle_velocities.clear()
        if moving:
            scene.obstacle_velocities["obstacle_red"] = np.zeros(3)
        controller = SafeQpController(DT)
        controller.attach_trajectory(report_trajectory(1))
        controller.reset(scene, scene.q0)
        assert (controller.posture_map is not None) == expected


def test_an_obstacle_moving_into_the_arm_never_freezes_it() -> None:
    """The red cylinder moves onto the arm's mid-plane (0.43 m/s) and stays there: the arm is
    pushed into it, gets out and goes on tracking as closely as the rows allow, never
    commanding zero velocity while the reference moves (37 such ticks, all in penetration,
    with the floor d / 2)."""
    from qp_redundancy.control.motion import Waypoints
    from qp_redundancy.control.simulate import simulate

    scene = Scene.load(SCENE)
    start = scene.obstacle_position("obstacle_red")
    points = [start, start, start + [0.0, -0.13, 0.0], start + [0.0, -0.13, 0.0]]
    motion = Waypoints(np.array([0.0, 0.5, 0.8, 3.0]), np.array(points))
    log = simulate(scene, SafeQpController(DT), report_trajectory(1), DT, motions={"obstacle_red": motion})
    assert_limits_hold_every_tick(log)
    assert log.distances.min() < 0  # the obstacle did reach into the arm
    assert not np.any(np.all(log.qdot[1:] == 0.0, axis=1))
    assert log.distances[-1].min() > 0  # and the arm is out of it at the end


def test_a_step_sliding_along_an_obstacle_inside_the_margin_is_not_cut_to_nothing() -> None:
    """Inside the margin the rows allow no first-order approach, and a step that slides
    (grad d . dq = 0 on every near pair) loses distance only to second order: the exact
    check lets it through instead of freezing the arm."""
    rng = np.random.default_rng(RNG_SEED + 2)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.reset(scene, scene.q0)
    slid = tried = 0
    for _ in range(STATES * 4):
        placed = state_near_an_obstacle(controller, scene, rng, lambda: 0.0015)
        if placed is None:
            continue
        q, pairs = placed
        near = pairs.gradients[pairs.distances < 0.01]
        if not len(near):
            continue
        # A direction in the null space of every near pair's gradient, at 2 rad/s.
        basis = np.linalg.svd(near)[2][np.linalg.matrix_rank(near) :]
        if not len(basis):
            continue
        dq = basis[0] / np.abs(basis[0]).max() * 2.0 * DT
        step = controller.exact_safe_step(q, dq, pairs)
        tried += 1
        slid += int(step.any())
    assert tried > 20 and slid == tried, (slid, tried)


def test_clearance_ascent_stops_short_of_the_kink_between_two_obstacles() -> None:
    """Two pairs at nearly the same distance whose gradients oppose along a self-motion (the
    arm between two posts): one tick of the ascent at the full gain would overshoot the soft
    minimum's peak and flip sides every tick; the lowered gain climbs towards it instead. One
    pair alone keeps the full gain."""
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT, posture_map=False)
    controller.reset(scene, scene.q0)
    q = scene.q0.copy()
    controller.kinematics.update(q)
    u = np.linalg.svd(controller.kinematics.ee_jacobian())[2][-1]  # a self-motion direction
    beta = controller.params.clearance_sharpness

    def soft_min(d: np.ndarray) -> float:
        return float(-np.log(np.exp(-beta * d).sum()) / beta)

    for rate in (0.3, 0.6):  # m/rad along u; at 0.1 the full gain stays below the flip
        pairs = PairSet(np.array([0.100, 0.1002]), np.array([rate * u, -rate * u]), np.zeros(2), np.zeros((2, 2), int))
        step = controller.secondary_step(pairs, q)  # posture pull 0 at q0, no map: the ascent alone
        before, after = soft_min(pairs.distances), soft_min(pairs.distances + pairs.gradients @ step)
        grad = SoftMin.of(pairs, beta).gradient
        full = DT * controller.params.clearance_gain * grad
        overshoot = soft_min(pairs.distances + pairs.gradients @ full)
        assert after > before > overshoot, (rate, before, after, overshoot)
    single = PairSet(np.array([0.1]), np.array([0.3 * u]), np.zeros(1), np.zeros((1, 2), int))
    assert controller.ascent_gain(single, SoftMin.of(single, beta)) == controller.params.clearance_gain


def test_damper_limit_as_a_mink_limit_admits_zero_velocity() -> None:
    """The same rows through mink's interface: h >= 0 wherever a pair is in range, and the
    limit inactive where none is."""
    rng = np.random.default_rng(RNG_SEED + 3)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.reset(scene, scene.q0)
    limit = VelocityDamperLimit(controller.kinematics, 0.005, 0.10, 20.0)
    active = 0
    for _ in range(STATES):
        q, _ = random_state(rng, scene)
        configuration = mink.Configuration(scene.model, q)
        constraint = limit.compute_qp_inequalities(configuration, DT)
        if constraint.inactive:
            assert len(measure_pairs(controller.kinematics.at(configuration), 0.10)) == 0
            continue
        active += 1
        assert constraint.G is not None and constraint.h is not None
        assert np.all(constraint.h >= 0.0) and np.all(constraint.G @ np.zeros(scene.nv) <= constraint.h)
    assert active > 10


def test_no_solve_fails_and_every_command_meets_the_rows_at_random_states() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    controller.attach_trajectory(None)
    controller.reset(scene, scene.q0)
    for tick in range(STATES):
        q, reference = random_state(rng, scene)
        qdot = controller(State(tick, tick * DT, q), reference)
        rows = controller.last_rows
        assert rows is not None
        # The command is the QP's (plus the second-order step, kept inside the rows).
        assert rows.violation(qdot * DT) <= 1e-7
    assert not [e for e in controller.events if e.kind in ("solver_failure", "solver_retry")]


def test_max_step_is_the_largest_step_that_meets_every_row() -> None:
    """t = max_step(start, d): start + t d meets every row (box and distance rows), and any
    longer step breaks one unless t = 1; random rows with a feasible start."""
    rng = np.random.default_rng(RNG_SEED + 5)
    bound = 0
    for _ in range(300):
        n, m = 7, int(rng.integers(0, 6))
        lb, ub = -rng.uniform(0.0, 0.05, n), rng.uniform(0.0, 0.05, n)
        rows = HardRows(lb, ub, rng.normal(size=(m, n)), rng.uniform(0.0, 0.01, m))
        start = rng.uniform(0.3, 0.7, n) * (ub - lb) + lb
        start *= 0.0 if m and rows.violation(start) > 0 else 1.0
        direction = rng.normal(size=n) * rng.uniform(0.001, 0.2)
        t = rows.max_step(start, direction)
        assert 0.0 <= t <= 1.0 and rows.violation(start + t * direction) <= 1e-12
        if t < 1.0:
            bound += 1
            assert rows.violation(start + (t + 1e-6) * direction) > 0.0
    assert bound > 100


def direct_least_squares(H: np.ndarray, f: np.ndarray, rows: HardRows) -> np.ndarray:
    """An independent oracle: quadprog (Goldfarb-Idnani, through qpsolvers) on
    min 1/2 x'Hx + f'x under the same rows."""
    keep = np.linalg.norm(rows.G, axis=1) > 1e-12 if len(rows.h) else np.zeros(0, bool)
    G, h = (rows.G[keep], rows.h[keep]) if keep.any() else (None, None)
    x = qpsolvers.solve_qp(H, f, G, h, lb=rows.lb, ub=rows.ub, solver="quadprog")
    assert x is not None
    return x


@pytest.mark.parametrize("path", ["daqp", "osqp_fallback"])
def test_tracking_is_least_squares_within_the_rows(path: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """With a reference the rows forbid reaching, the command's tracking residual equals the
    least-squares optimum under the rows, also when daqp is made to fail."""
    rng = np.random.default_rng(RNG_SEED + 2)
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT, second_order=False)
    controller.reset(scene, scene.q0)
    if path == "osqp_fallback":
        monkeypatch.setattr(controller.solver, "_daqp", lambda *args, **kwargs: None)
    checked = 0
    for _ in range(STATES):
        q, _ = random_state(rng, scene)
        rows = rows_at(controller, q)
        J = controller.kinematics.ee_jacobian()
        target_step = rng.normal(size=3) * 0.05  # 5 cm in one tick: beyond the speed box
        H = J.T @ J + controller.params.secondary_weight * np.eye(scene.nv)
        f = -(J.T @ target_step)
        dq = controller.solve(None, H, f, rows)
        oracle = direct_least_squares(H, f, rows)
        assert rows.violation(dq) <= 1e-7
        cost = lambda x: 0.5 * x @ H @ x + f @ x  # noqa: E731
        assert cost(dq) == pytest.approx(cost(oracle), rel=1e-6, abs=1e-12)
        residual, residual_oracle = np.linalg.norm(J @ dq - target_step), np.linalg.norm(J @ oracle - target_step)
        assert residual == pytest.approx(residual_oracle, abs=1e-6)
        checked += 1
    assert checked == STATES


def test_last_resort_moves_towards_the_reference(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every solver failing: the command is the least-squares step scaled into the rows, not
    zero velocity, and the failure is reported."""
    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    trajectory = report_trajectory(1)
    controller.attach_trajectory(trajectory)
    controller.reset(scene, scene.q0)
    monkeypatch.setattr(controller.solver, "_daqp", lambda *args, **kwargs: None)
    monkeypatch.setattr(controller.solver, "_osqp_solve", lambda *args, **kwargs: None)
    qdot = controller(State(50, 0.5, scene.q0.copy()), trajectory(0.5))
    assert np.linalg.norm(qdot) > 0.1
    assert controller.last_rows is not None
    assert controller.last_rows.violation(qdot * DT) <= 1e-9
    assert [e.kind for e in controller.events] == ["solver_failure"]


def test_lever_bound_covers_every_arm_point_motion() -> None:
    """No arm point moves by more than L sum|dq| over a step: checked on the arm geoms' corner
    points of their bounding boxes, at random configurations and steps."""
    rng = np.random.default_rng(RNG_SEED + 4)
    scene = Scene.load(SCENE)
    bound = lever_bound_m(scene)
    data = mujoco.MjData(scene.model)
    model = scene.model
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)

    def points(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out = []
        for g in scene.arm_geom_ids:
            local = model.geom_aabb[g, :3] + corners * model.geom_aabb[g, 3:]
            out.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
        return np.vstack(out)

    for _ in range(STATES):
        q = rng.uniform(np.maximum(scene.joint_lower, -np.pi), np.minimum(scene.joint_upper, np.pi))
        dq = rng.normal(size=scene.nv) * 0.05
        moved = np.linalg.norm(points(q + dq) - points(q), axis=1).max()
        assert moved <= bound * np.abs(dq).sum()


def test_rates_beyond_one_tick_are_refused() -> None:
    """gain dt > 1 or damper_gain dt > 1 would overshoot in one tick: a ConfigError naming the key."""
    with pytest.raises(ConfigError) as error:
        SafeQpController(DT, gain=150.0)
    assert error.value.key == "gain"
    with pytest.raises(ConfigError) as error:
        SafeQpController(DT, damper_gain=200.0)
    assert error.value.key == "damper_gain"


@pytest.mark.parametrize(
    ("controller_type", "min_clearance_m"),
    [(SafeQpController, 0.055), (PreviewQpController, 0.06)],  # the target is 0.06 m; see README
)
def test_report_scene_precision_clearance_and_limits(controller_type: type, min_clearance_m: float) -> None:
    log = run_controller(controller_type(DT), trajectory=report_trajectory(10))
    assert_limits_hold_every_tick(log)
    metrics = compute_metrics(log)
    error, _ = tick_series(log)
    assert metrics["solver_failures"] == 0 and not log.events
    assert error[int(round(0.1 / DT)) :].max() <= 20e-6  # after the first 0.1 s, every period
    assert max(metrics["endpoint_errors_m"]) <= 16e-6  # every arrival at PA and PB
    assert metrics["min_clearance_m"] >= min_clearance_m
    assert metrics["periods_completed"] == 10


def test_waypoint_path_is_previewed_without_a_posture_map() -> None:
    """On a path that is not a line the controller reads the path ahead (no map: it is
    tabulated along a segment only) and keeps every limit, with no solver event."""
    trajectory = waypoint_path([[0.617, -0.15, 0.199], [0.617, 0.15, 0.199], [0.55, 0.0, 0.3]], 1.0, 0.2, 1, True)
    controller = SafeQpController(DT)
    log = run_controller(controller, trajectory=trajectory)
    assert controller.posture_map is None
    assert_limits_hold_every_tick(log)
    error, clearance = tick_series(log)
    assert not log.events and clearance.min() > 0.0
    assert error[int(round(1.0 / DT)) :].max() <= 20e-6  # after the approach from the start pose


def test_second_order_resolve_under_a_truncating_row_keeps_the_rows_and_reports_only_what_it_uses(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A speed box that truncates the chord-Newton correction: the re-solve's command is kept
    only if it predicts a smaller error, meets the rows, and its retry is reported once; a
    re-solve that needed the last resort is dropped without an event."""
    from qp_redundancy.control.controllers.hard_rows import RowSolution

    scene = Scene.load(SCENE)
    controller = SafeQpController(DT)
    trajectory = report_trajectory(1)
    controller.attach_trajectory(trajectory)
    controller.reset(scene, scene.q0)
    q = scene.q0.copy()
    rows = rows_at(controller, q)
    J = controller.kinematics.ee_jacobian().copy()
    target = controller.kinematics.ee_position() + np.array([0.0, 0.03, 0.0])  # 3 cm: curvature shows
    H = J.T @ J + controller.params.secondary_weight * np.eye(scene.nv)
    f = -(J.T @ (target - controller.kinematics.ee_position()))
    dq = controller.solve(None, H, f, rows)
    # The joint the correction moves most held at the first step's own extent: the correction
    # cannot be added in full, the other joints can take it.
    correction = J.T @ np.linalg.solve(J @ J.T, target - _fk(scene, q + dq))
    j = int(np.argmax(np.abs(correction)))
    lb, ub = rows.lb.copy(), rows.ub.copy()
    lb[j], ub[j] = min(dq[j], 0.0) - 1e-12, max(dq[j], 0.0) + 1e-12
    tight = HardRows(lb, ub, rows.G, rows.h)
    state = State(3, 0.03, q)
    step = tight.max_step(dq, correction)
    assert step < 1.0  # the row truncates the correction
    scaled = dq + step * correction
    real_solve = controller.solver.solve
    for path in ("retry", "last_resort"):
        controller.events.clear()
        monkeypatch.setattr(
            controller.solver, "solve", lambda H_, f_, r_, path=path: RowSolution(real_solve(H_, f_, r_).dq, path)
        )
        out = controller.second_order_step(state, dq, target, tight, H, f)
        assert tight.violation(out) <= 1e-7
        kinds = [e.kind for e in controller.events]
        if path == "last_resort":
            assert kinds == []
            np.testing.assert_allclose(out, scaled, atol=1e-12)
            continue
        error = np.linalg.norm(target - _fk(scene, q + out))
        assert error <= np.linalg.norm(target - _fk(scene, q + scaled)) + 1e-15
        assert kinds == ([] if np.allclose(out, scaled, atol=1e-14) else ["solver_retry"])
        controller.second_order_step(state, dq, target, tight, H, f)
        assert [e.kind for e in controller.events].count("solver_retry") == kinds.count("solver_retry")  # once a tick
        resolved_out = out
    assert not np.allclose(resolved_out, scaled)  # the re-solve was better here: the branch was exercised


def _fk(scene: Scene, q: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(scene.model)
    data.qpos[:] = q
    mujoco.mj_kinematics(scene.model, data)
    return data.site_xpos[scene.ee_site_id].copy()


def test_posture_map_rate_is_the_capped_pull_plus_the_map_posture_own_rate() -> None:
    """dq_sec's map term is dt clip(k_m (q_m(t) - q) + (q_m(t + dt) - q_m(t)) / dt, v_m), with
    q_m read from the map at the reference's own parameter, and without feedforward the pull
    alone; checked against the map and the trajectory directly."""
    from qp_redundancy.control.controllers.safe_qp_params import SafeQpParams

    scene = Scene.load(SCENE)
    trajectory = report_trajectory(1)
    q = scene.q0.copy()
    q[2] += 0.05  # off the map's posture, so that the pull is not zero
    for feedforward in (True, False):
        params = SafeQpParams(clearance_gain=0.0, posture_map_feedforward=feedforward, posture_map_speed=1e3)
        controller = SafeQpController(DT, params)
        controller.attach_trajectory(trajectory)
        controller.reset(scene, scene.q0)
        posture_map = controller.posture_map
        assert posture_map is not None
        time = 0.93  # the leg's final blend: the map's posture moves, and not at a constant rate
        lead = params.posture_map_lookahead  # q_m(t) = q_map(s(t + T))
        q_m = [posture_map(posture_map.parameter(trajectory(t + lead).position)) for t in (time - DT, time, time + DT)]
        # A backward difference would differ here, so the forward one is what is checked.
        assert np.linalg.norm((q_m[2] - q_m[1]) - (q_m[1] - q_m[0])) > 1e-5
        q_m = q_m[1:]
        rate = params.posture_map_gain * (q_m[0] - q) + feedforward * (q_m[1] - q_m[0]) / DT
        controller.kinematics.update(q)
        step = controller.secondary_step(measure_pairs(controller.kinematics, 0.0), q, time)
        np.testing.assert_allclose(step, DT * rate, atol=1e-12)
        assert np.linalg.norm(q_m[1] - q_m[0]) > 1e-4  # the feedforward term is not vanishing
        # Under a cap below |rate| the step keeps the rate's direction at the cap's speed.
        controller.params.posture_map_speed = 0.5
        assert np.linalg.norm(rate) > 0.5
        step = controller.secondary_step(measure_pairs(controller.kinematics, 0.0), q, time)
        np.testing.assert_allclose(step, DT * 0.5 * rate / np.linalg.norm(rate), atol=1e-12)


def test_posture_map_feedforward_removes_the_lag_behind_the_map() -> None:
    """With the map posture's rate fed forward the arm stays closer to q_m(t) along the run
    than with the pull alone (a first-order lag of 1/k_m behind a moving target)."""
    trajectory = report_trajectory(2)
    lag = {}
    for feedforward in (True, False):
        controller = SafeQpController(
            DT, clearance_gain=0.0, posture_map_feedforward=feedforward, posture_map_lookahead=0.0
        )
        log = run_controller(controller, trajectory=trajectory)
        assert controller.posture_map is not None
        assert_limits_hold_every_tick(log)
        targets = np.array([controller._posture_target(t) for t in log.time])
        settled = log.time > trajectory.leg_time
        lag[feedforward] = float(np.median(np.linalg.norm(log.q[settled] - targets[settled], axis=1)))
    assert lag[True] < 0.5 * lag[False], lag
