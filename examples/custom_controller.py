"""A controller type of your own, registered once, used from YAML and from Python.

Damped least squares on the end-effector position:

    qdot = J^T (J J^T + lambda^2 I)^-1 (v_d + K (p_d - p))

J the 3 x n position Jacobian of the end-effector site, lambda the damping (m/rad, since
J J^T is in m^2/rad^2), K the feedback gain (1/s). No null-space term and no limits: the law
alone. An experiment file uses it by naming this file under ``plugins``:

    plugins: [custom_controller.py]
    controllers:
      dls: {type: dls, damping: 0.05, gain: 50}

What a controller type gives: ``type_name`` (what ``type:`` says), ``params_type`` (a
dataclass; its annotated fields are checked like every configuration key), ``reset`` (prepare
a run on a scene) and ``__call__`` (qdot for one tick), and optionally ``check_scene`` (refuse
a scene or dt the parameters cannot serve, before any run), ``bind_scene`` (complete the
parameters from the scene) and ``attach_trajectory`` (the whole reference, for preview).

Run: python examples/custom_controller.py
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from qp_redundancy import Controller, LineTrajectory, Scene, build_controller, register_controller, simulate
from qp_redundancy.control.kinematics import Kinematics
from qp_redundancy.control.params import Ge, join
from qp_redundancy.errors import ConfigError

if TYPE_CHECKING:
    from qp_redundancy import Reference, State


@dataclass
class DlsParams:
    """Damping lambda (m/rad, >= 0; 0 is the plain pseudoinverse) and gain K (1/s)."""

    damping: Annotated[float, Ge(0.0)] = 0.05
    gain: Annotated[float, Ge(0.0)] = 50.0


@register_controller
class DlsController(Controller[DlsParams]):
    """qdot = J^T (J J^T + lambda^2 I)^-1 (v_d + K (p_d - p))."""

    type_name = "dls"
    params_type = DlsParams

    @classmethod
    def check_scene(cls, params: DlsParams, scene: Scene, dt: float, source: str, key: str) -> None:
        if params.gain * dt > 2.0:  # the error is (1 - K dt) times the last tick's: past 2 it grows
            raise ConfigError(
                source, join(key, "gain"), f"expected gain * dt <= 2 (dt = {dt:g} s), got {params.gain!r}"
            )

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        self.kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), distance_cutoff=0.0)
        self._damping = self.params.damping**2 * np.eye(3)

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        kinematics = self.kinematics
        kinematics.update(state.q)  # forward kinematics once; the Jacobian is cached for the tick
        J = kinematics.ee_jacobian()
        v = reference.velocity + self.params.gain * (reference.position - kinematics.ee_position())
        return np.asarray(J.T @ np.linalg.solve(J @ J.T + self._damping, v))


if __name__ == "__main__":
    scene = Scene.load("xarm7_obstacles")  # a shipped scene, found by name from any folder
    trajectory = LineTrajectory.for_periods([0.617, -0.2, 0.199], [0.617, 0.2, 0.199], periods=1)
    for controller in (DlsController(0.01, damping=0.05), build_controller({"type": "dls", "damping": 0.005}, 0.01)):
        log = simulate(scene, controller, trajectory, dt=0.01)
        error_mm = np.linalg.norm(log.error, axis=1).max() * 1e3
        print(
            f"dls, lambda {controller.params.damping:g} m/rad: largest tracking error {error_mm:.3f} mm, "
            f"smallest clearance {log.distances.min() * 100:.2f} cm (no obstacle term: it does not avoid)"
        )
