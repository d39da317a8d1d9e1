"""The original law: exactly its formula, both criterion variants, and its tracking bound."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.controllers import PseudoinverseController
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.simulate import simulate
from qp_redundancy.control.state import State
from qp_redundancy.control.trajectory import Sample
from qp_redundancy.harness.metrics import compute_metrics
from tests.helpers import DT, SCENE, report_trajectory
from tests.test_scene import spec_transforms

H = 1e-6


def numeric_jacobian(q: np.ndarray, frame: int) -> np.ndarray:
    """d(origin of frame `frame`)/dq from SPEC's transforms, by central differences."""
    columns = []
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = H
        plus, minus = spec_transforms(q + dq)[frame - 1], spec_transforms(q - dq)[frame - 1]
        columns.append((plus[:3, 3] - minus[:3, 3]) / (2 * H))
    return np.array(columns).T


def reference_law(q, reference, criterion, k1=150.0, k2=10.0, k3=15.0, kc=10.0) -> np.ndarray:
    """The law written out from SPEC.md with independent kinematics."""
    frames = spec_transforms(q)
    J = numeric_jacobian(q, 7)
    pinv = np.linalg.pinv(J)
    null = np.eye(7) - pinv @ J
    y4, y3 = frames[3][1, 3], frames[2][1, 3]
    g4, g3 = numeric_jacobian(q, 4)[1], numeric_jacobian(q, 3)[1]
    if criterion == "obstacle":  # ascend D1 = Kc/2 (y4 - 0.2)^2, D2 = Kc/2 (y3 + 0.2)^2
        xi1, xi2 = kc * (y4 - 0.2) * g4, kc * (y3 + 0.2) * g3
    else:  # descend Kc/2 (y - 0)^2
        xi1, xi2 = -kc * y4 * g4, -kc * y3 * g3
    error = reference.position - frames[6][:3, 3]
    return pinv @ (reference.velocity + k1 * error) + null @ (k2 * xi1 + k3 * xi2)


@pytest.mark.parametrize("criterion", ["midpoint", "obstacle"])
def test_law_equals_its_formula(scene: Scene, criterion: str) -> None:
    rng = np.random.default_rng(2)
    controller = PseudoinverseController(DT, criterion=criterion)
    controller.reset(scene, scene.q0)
    for tick in range(10):
        q = scene.q0 + rng.normal(scale=0.2, size=7)
        reference = Sample(np.array([0.6, rng.uniform(-0.2, 0.2), 0.2]), rng.normal(size=3) * 0.3, np.zeros(3))
        qdot = controller(State(tick, tick * DT, q), reference)
        np.testing.assert_allclose(qdot, reference_law(q, reference, criterion), atol=2e-5, rtol=1e-6)


@pytest.mark.parametrize("criterion, sign", [("midpoint", -1.0), ("obstacle", 1.0)])
def test_null_space_term_moves_the_criterion_the_documented_way(scene: Scene, criterion: str, sign: float) -> None:
    """With the tracking term removed, the command leaves the end effector still (J qdot = 0)
    and descends (midpoint) or ascends (obstacle) D1 + D2."""
    controller = PseudoinverseController(DT, criterion=criterion, k1=0.0)
    controller.reset(scene, scene.q0)
    q = scene.q0 + np.array([0.25, 0.05, -0.1, 0.05, 0.2, -0.05, 0.1])
    p = spec_transforms(q)[6][:3, 3]
    qdot = controller(State(0, 0.0, q), Sample(p, np.zeros(3), np.zeros(3)))
    np.testing.assert_allclose(numeric_jacobian(q, 7) @ qdot, 0.0, atol=1e-6)

    def criteria(x: np.ndarray) -> float:
        f = spec_transforms(x)
        y4, y3 = f[3][1, 3], f[2][1, 3]
        if criterion == "obstacle":
            return 0.5 * ((y4 - 0.2) ** 2 + (y3 + 0.2) ** 2)
        return 0.5 * (y4**2 + y3**2)

    change = criteria(q + 1e-4 * qdot) - criteria(q)
    assert sign * change > 0


def run(criterion: str):
    scene = Scene.load(SCENE)
    controller = PseudoinverseController(DT, criterion=criterion)
    return compute_metrics(simulate(scene, controller, report_trajectory(10), DT))


def test_midpoint_variant_tracks_within_its_measured_bound_over_10_periods() -> None:
    metrics = run("midpoint")
    # Measured: max error 0.223 mm (the 0.21 mm offset of q0 from the line included),
    # endpoint error <= 0.03 mm, min clearance 1.46 cm, every period completed.
    assert metrics["ee_error_max_m"] < 0.25e-3
    assert max(metrics["endpoint_errors_m"]) < 0.05e-3
    assert metrics["min_clearance_m"] > 0.01
    assert metrics["periods_completed"] == 10
    assert metrics["ticks"] == 2101


def test_obstacle_variant_tracks_but_runs_into_the_red_cylinder() -> None:
    metrics = run("obstacle")
    # Measured: max error 0.73 mm, and the arm ends up inside the red cylinder (clearance
    # about -11 cm): ascending both criteria is not obstacle avoidance.
    assert metrics["ee_error_max_m"] < 0.8e-3
    assert metrics["min_clearance_by_obstacle_m"]["obstacle_red"] < 0
    assert metrics["periods_completed"] == 0
