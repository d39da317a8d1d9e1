"""The three-phase reference: boundary values, C2 continuity, leg length, arrivals."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.trajectory import LegProfile, LineTrajectory
from tests.helpers import PA, PB, report_trajectory

EPS = 1e-12  # jerk (< 1e3 m/s^3 here) times EPS stays below the 1e-9 tolerance


def test_leg_profile_boundaries_and_phases() -> None:
    profile = LegProfile(leg_time=1.0, blend=0.1)
    assert profile(0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert profile(1.0) == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    speed = 1.0 / 0.9
    for tau in (0.1, 0.3, 0.5, 0.9):
        s, v, a = profile(tau)
        assert v == pytest.approx(speed, abs=1e-12) and a == pytest.approx(0.0, abs=1e-9)
    assert profile(0.5)[0] == pytest.approx(0.5, abs=1e-12)  # symmetric about mid-leg
    # Quintic blend: the acceleration peaks inside the blend and is zero at its ends.
    peak = max(abs(profile(t)[2]) for t in np.linspace(0, 0.1, 101))
    assert peak > 0 and abs(profile(0.1)[2]) < 1e-9


@pytest.mark.parametrize("blend", [0.05, 0.1, 0.25, 0.5])
def test_c2_continuity_at_every_boundary(blend: float) -> None:
    trajectory = LineTrajectory.for_periods(PA, PB, periods=2, leg_time=1.3, blend=blend)
    boundaries = []
    for leg in range(trajectory.legs):
        start = leg * trajectory.leg_time
        boundaries += [start, start + blend * trajectory.leg_time, start + (1 - blend) * trajectory.leg_time]
    boundaries.append(trajectory.duration)
    for t in boundaries[1:-1]:
        before, after = trajectory(t - EPS), trajectory(t + EPS)
        # One-sided limits at t, each side extrapolated to t by its own Taylor expansion.
        left_p = before.position + EPS * before.velocity + 0.5 * EPS**2 * before.acceleration
        right_p = after.position - EPS * after.velocity + 0.5 * EPS**2 * after.acceleration
        np.testing.assert_allclose(left_p, right_p, atol=1e-9, rtol=0)
        np.testing.assert_allclose(
            before.velocity + EPS * before.acceleration,
            after.velocity - EPS * after.acceleration,
            atol=1e-9,
            rtol=0,
        )
        np.testing.assert_allclose(before.acceleration, after.acceleration, atol=1e-9, rtol=0)


def test_velocity_and_acceleration_are_the_derivatives() -> None:
    trajectory = report_trajectory(periods=1)
    h = 1e-6
    for t in np.linspace(0.01, trajectory.duration - 0.01, 97):
        p_minus, p, p_plus = trajectory(t - h), trajectory(t), trajectory(t + h)
        np.testing.assert_allclose((p_plus.position - p_minus.position) / (2 * h), p.velocity, atol=1e-6)
        np.testing.assert_allclose((p_plus.velocity - p_minus.velocity) / (2 * h), p.acceleration, atol=1e-4)


def test_legs_run_start_pb_pa_pb_and_have_the_segment_length() -> None:
    trajectory = report_trajectory(periods=2)
    np.testing.assert_allclose(trajectory(0.0).position, (PA + PB) / 2)
    expected = [PB, PA, PB, PA, PB]
    for (t, label), point in zip(trajectory.arrivals(), expected):
        np.testing.assert_allclose(trajectory(t).position, point, atol=1e-12)
        np.testing.assert_allclose(trajectory(t).velocity, 0.0, atol=1e-12)
        assert label == ("PB" if point is PB else "PA")
    # A full leg covers the 0.4 m segment; the path length of leg 2 integrates to it too.
    times = np.linspace(1.0, 2.0, 20001)
    speeds = [np.linalg.norm(trajectory(t).velocity) for t in times]
    assert np.trapezoid(speeds, times) == pytest.approx(0.4, abs=1e-6)
    assert np.linalg.norm(PB - PA) == pytest.approx(0.4)
    # Every point of the reference lies on the line x = 0.617, z = 0.199.
    for t in np.linspace(0, trajectory.duration, 333):
        p = trajectory(t).position
        assert p[0] == pytest.approx(0.617) and p[2] == pytest.approx(0.199)
        assert -0.2 - 1e-12 <= p[1] <= 0.2 + 1e-12


def test_period_end_times() -> None:
    trajectory = report_trajectory(periods=3)
    assert trajectory.period_end_times() == [3.0, 5.0, 7.0]
    assert trajectory.duration == 7.0
