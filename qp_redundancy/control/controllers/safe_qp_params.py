"""Parameters of ``safe_qp`` and their check against the control period."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from ...errors import ConfigError
from ..params import Ge, Gt, Le, join

# k dt may exceed 1 by rounding only.
_RATE_TOLERANCE = 1e-12
# The posture map is built at reset by one local clearance maximisation per point, about
# 7 ms each on the xArm on a 2-core machine: 1000 points take 7 s before the first tick (and
# are under a millimetre apart on a line of tens of centimetres, finer than the pull can
# follow); 10^8 points would take a week.
MAX_POSTURE_MAP_POINTS = 1000


@dataclass
class SafeQpParams:
    """Parameters of ``safe_qp`` (equations in :class:`SafeQpController`).

    Attributes:
        gain: end-effector feedback gain k (1/s); alpha = k dt is the fraction of the current
            error removed in one tick (k dt <= 1; 100 at dt = 0.01 s is dead-beat).
        second_order: re-linearise once inside the tick (a chord-Newton correction from the
            predicted configuration q + dq, kept inside every hard row).
        safety_distance: d_s (m), the distance the velocity damper never lets the arm cross.
        detection_distance: d_i (m); arm-obstacle pairs closer than this get a hard row.
        damper_gain: k_d (1/s) of the damper d' >= -k_d (d - d_s) (k_d dt <= 1).
        clearance_gain: k_c (rad^2/(m s)); null-space ascent dq_c = k dt grad f, with f
            the soft minimum of all arm-obstacle distances and k = k_c unless one tick would
            overshoot f's peak (then lower; see ``SafeQpController.ascent_gain``).
        clearance_sharpness: beta (1/m) of the soft minimum f = -1/beta log sum exp(-beta d).
        clearance_band: pairs farther than the closest exact distance plus this (m) are left
            out of f (their weight is below exp(-beta band)).
        clearance_speed: cap (rad/s) on |dq_c| / dt.
        posture_gain: k_p (1/s) of the pull q* - q towards ``posture_target``.
        posture_target: joint positions (rad), or None for the initial configuration.
        secondary_weight: lambda (m^2/rad^2), the weight of ||dq - dq_sec||^2 against the
            tracking residual ||J dq - dp*||^2 (m^2); small = tracking first.
        velocity_limit: joint-speed bound (rad/s).
        position_limit_gain: fraction of the distance to a joint limit allowed per tick.
        posture_map: anticipation by the clearance-maximising posture: at reset, tabulate
            q_map(s) = argmax min d over the configurations with the end effector at
            pa + s (pb - pa) (needs the trajectory handed over before the run), and pull q
            towards q_m = q_map(s(t + lookahead)), with its rate along the reference fed
            forward, in the null space of tracking. Not built when an obstacle has a motion
            law (the map is solved for the obstacles where they stand at reset).
        posture_map_gain: k_m (1/s) of that pull.
        posture_map_feedforward: add the map posture's own rate q_m' (rad/s) along the
            reference to the pull, so that the arm follows the map without lag (use with
            ``posture_map_lookahead`` 0; off by default: it raised the clearance on the xArm's
            random scenes but cost clearance and success on the Panda's, see the README).
        posture_map_speed: cap v_m (rad/s) on the Euclidean norm |k_m (q_m - q) + q_m'| over
            all joints, so that a jump of the table never becomes a jump of the command (the
            joint-speed box, not this cap, bounds each joint).
        posture_map_points: points of the table along PA-PB (at most
            :data:`MAX_POSTURE_MAP_POINTS`).
        posture_map_smoothness: weight (m/rad^2) anchoring each table entry to its
            neighbour's configuration (the clearance maximum is often a plateau).
        posture_map_lookahead: T, how far ahead (s) along the reference the target is read:
            a lead that makes up for the pull's lag 1/k_m (0 with the feedforward).
        preview: read the next tick's reference from the trajectory when the loop hands it
            over (else a Taylor extrapolation with the jerk estimated from past accelerations).
    """

    gain: Annotated[float, Ge(0.0)] = 100.0
    second_order: bool = True
    safety_distance: Annotated[float, Ge(0.0)] = 0.005
    detection_distance: Annotated[float, Gt(0.0)] = 0.10
    damper_gain: Annotated[float, Gt(0.0)] = 40.0
    clearance_gain: Annotated[float, Ge(0.0)] = 50.0
    clearance_sharpness: Annotated[float, Gt(0.0)] = 200.0
    clearance_band: Annotated[float, Gt(0.0)] = 0.03
    clearance_speed: Annotated[float, Gt(0.0)] = 20.0
    posture_gain: Annotated[float, Ge(0.0)] = 0.0
    posture_target: list[float] | None = None
    secondary_weight: Annotated[float, Gt(0.0)] = 1e-4
    velocity_limit: Annotated[float, Gt(0.0)] = math.pi
    position_limit_gain: Annotated[float, Gt(0.0), Le(1.0)] = 0.95
    posture_map: bool = True
    posture_map_gain: Annotated[float, Ge(0.0)] = 10.0
    posture_map_feedforward: bool = False
    posture_map_speed: Annotated[float, Gt(0.0)] = 6.0
    posture_map_points: Annotated[int, Ge(3), Le(MAX_POSTURE_MAP_POINTS)] = 15
    posture_map_lookahead: Annotated[float, Ge(0.0)] = 0.1
    posture_map_smoothness: Annotated[float, Ge(0.0)] = 0.01
    preview: bool = True


def check_rates(params: SafeQpParams, dt: float, source: str, key: str) -> None:
    """Check the parameters against the control period.

    Args:
        params: the parameters.
        dt: the control period (s).
        source: the file named in errors.
        key: the controller's dotted key.

    Raises:
        ConfigError: k dt > 1 or k_d dt > 1 (the step would overshoot in one tick), or
            d_i <= d_s (no pair could be detected before it is inside the margin).
    """
    if params.gain * dt > 1.0 + _RATE_TOLERANCE:
        raise ConfigError(source, join(key, "gain"), f"expected gain * dt <= 1 (dt = {dt:g} s), got {params.gain!r}")
    if params.damper_gain * dt > 1.0 + _RATE_TOLERANCE:
        raise ConfigError(
            source,
            join(key, "damper_gain"),
            f"expected damper_gain * dt <= 1 (dt = {dt:g} s), got {params.damper_gain!r}",
        )
    if params.detection_distance <= params.safety_distance:
        raise ConfigError(
            source,
            join(key, "detection_distance"),
            f"expected a value > safety_distance ({params.safety_distance:g}), got {params.detection_distance!r}",
        )
