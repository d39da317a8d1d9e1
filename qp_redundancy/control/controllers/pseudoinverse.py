"""The reference report's law: pseudoinverse tracking plus null-space gradient terms."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from ...errors import ConfigError
from ..kinematics import Kinematics
from ..params import Ge, OneOf, join
from ..tasks.base import AXES, CriterionPoints, check_criterion_points, criterion_points
from .base import Controller, register_controller

if TYPE_CHECKING:
    from ..scene import Scene
    from ..state import Reference, State


@dataclass
class PseudoinverseParams:
    """qdot = J+ (pdot_d + K1 e) + K2 (I - J+J) xi1 + K3 (I - J+J) xi2 (see the controller);
    K1 in 1/s, K2 and K3 unitless, Kc in 1/s. ``frames`` (bodies) and ``obstacles`` are those
    of D1 and D2, in that order (default: the bodies of the 4th and 3rd joints and the
    scene's first two obstacles; on the xArm scene link4, link3, obstacle_red, obstacle_green);
    ``axis`` is the world coordinate the criteria use."""

    k1: Annotated[float, Ge(0.0)] = 150.0
    k2: Annotated[float, Ge(0.0)] = 10.0
    k3: Annotated[float, Ge(0.0)] = 15.0
    kc: Annotated[float, Ge(0.0)] = 10.0
    criterion: Annotated[str, OneOf("midpoint", "obstacle")] = "midpoint"
    frames: list[str] | None = None
    obstacles: list[str] | None = None
    axis: Annotated[str, OneOf(*AXES)] = "y"


@register_controller
class PseudoinverseController(Controller[PseudoinverseParams]):
    """qdot = J+ (pdot_d + K1 (p_d - p)) + K2 (I - J+J) xi1 + K3 (I - J+J) xi2.

    J is the 3 x n position Jacobian of the end-effector site and J+ its Moore-Penrose
    pseudoinverse. xi_i is a gradient of a criterion D_i on the y-coordinate (``axis``) of a
    frame origin (``frames``: frame 4 for D1, frame 3 for D2 by default), with J_y(j) the
    y-row of that origin's Jacobian, y_red and y_green those of ``obstacles``:

    ``criterion: obstacle`` (the report's formulas, gradient *ascent*, so the distance grows):
        D1 = 1/2 Kc (y_4 - y_red)^2,    xi1 = +grad D1 = Kc (y_4 - y_red) J_y(4)^T
        D2 = 1/2 Kc (y_3 - y_green)^2,  xi2 = +grad D2 = Kc (y_3 - y_green) J_y(3)^T
    ``criterion: midpoint`` (both origins pulled to the mid-plane, gradient *descent*):
        D_i = 1/2 Kc (y_j - y_mid)^2,   xi_i = -grad D_i = -Kc (y_j - y_mid) J_y(j)^T
    with y_mid = (y_red + y_green) / 2. The obstacles' y are read from the scene every tick.
    """

    type_name = "pseudoinverse"
    params_type = PseudoinverseParams

    @classmethod
    def bind_scene(cls, params: PseudoinverseParams, scene: Scene, source: str, key: str) -> PseudoinverseParams:
        """The criteria's frames and obstacles filled in from the scene where not given."""
        if not (params.k2 or params.k3):
            return params
        check_criterion_points(scene, params.frames, params.obstacles, source, key)
        points = criterion_points(scene, params.frames, params.obstacles, params.axis)
        frames = list(points.frames)
        names = {gid: name for name, gid in scene.obstacle_ids.items()}
        return dataclasses.replace(params, frames=frames, obstacles=[names[g] for g in points.obstacles])

    @classmethod
    def check_scene(cls, params: PseudoinverseParams, scene: Scene, dt: float, source: str, key: str) -> None:
        # The tracking error of one tick is (1 - k1 dt) times the last one's: past 2 it grows.
        if params.k1 * dt > 2.0:
            raise ConfigError(
                source, join(key, "k1"), f"expected k1 * dt <= 2 (stable tracking; dt = {dt:g} s), got {params.k1!r}"
            )
        if params.k2 or params.k3:
            check_criterion_points(scene, params.frames, params.obstacles, source, key)

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        self.scene = scene
        self.kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), distance_cutoff=0.0)
        self._eye = np.eye(scene.nv)
        p = self.params
        self.points: CriterionPoints | None = (
            criterion_points(scene, p.frames, p.obstacles, p.axis) if (p.k2 or p.k3) else None
        )

    def _criterion_gradients(self) -> tuple[np.ndarray, np.ndarray]:
        kin, p, points = self.kinematics, self.params, self.points
        if points is None:  # k2 = k3 = 0: no criterion
            return np.zeros(self.scene.nv), np.zeros(self.scene.nv)
        (frame1, frame2), (obstacle1, obstacle2), a = points.frames, points.obstacles, points.axis
        y_red = self.scene.model.geom_pos[obstacle1, a]
        y_green = self.scene.model.geom_pos[obstacle2, a]
        y1, y2 = kin.frame_origin(frame1)[a], kin.frame_origin(frame2)[a]
        grad_y1, grad_y2 = kin.frame_jacobian(frame1)[a], kin.frame_jacobian(frame2)[a]
        if p.criterion == "obstacle":
            return p.kc * (y1 - y_red) * grad_y1, p.kc * (y2 - y_green) * grad_y2
        y_mid = 0.5 * (y_red + y_green)
        return -p.kc * (y1 - y_mid) * grad_y1, -p.kc * (y2 - y_mid) * grad_y2

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        kin, p = self.kinematics, self.params
        kin.update(state.q)
        jacobian = kin.ee_jacobian()
        pinv = np.linalg.pinv(jacobian)
        null_space = self._eye - pinv @ jacobian
        error = reference.position - kin.ee_position()
        xi1, xi2 = self._criterion_gradients()
        return pinv @ (reference.velocity + p.k1 * error) + null_space @ (p.k2 * xi1 + p.k3 * xi2)
