"""What the commanded joint velocities drive: a perfect integrator, or MuJoCo physics."""

from __future__ import annotations

import abc
import math

import mujoco
import numpy as np

from ..errors import ConfigError
from .scene import Scene
from .state import Event

# dt must be a whole number of physics steps to this relative precision.
SUBSTEP_TOLERANCE = 1e-9


def substeps(dt: float, timestep: float) -> int:
    """The number of physics steps of ``timestep`` (s) in one control tick ``dt`` (s).

    Raises:
        ValueError: dt is not a whole multiple (at least one) of the timestep.
    """
    steps = dt / timestep
    count = round(steps) if math.isfinite(steps) else 0
    if count < 1 or abs(steps - count) > SUBSTEP_TOLERANCE * max(1.0, steps):
        raise ValueError(f"expected dt a whole multiple of the scene's timestep {timestep} s, got {dt}")
    return int(count)


class Plant(abc.ABC):
    """Holds the arm's true state; ``apply(qdot, tick)`` advances it by one control tick."""

    def __init__(self, scene: Scene, q0: np.ndarray, dt: float):
        self.scene, self.dt = scene, float(dt)
        self.events: list[Event] = []

    @property
    @abc.abstractmethod
    def q(self) -> np.ndarray:
        """The measured joint positions."""

    @abc.abstractmethod
    def apply(self, qdot: np.ndarray, tick: int) -> None: ...

    @abc.abstractmethod
    def hold(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` (after a non-finite state)."""


def integrate(q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
    """q(t + dt) = q(t) + qdot dt."""
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is caught next tick
        return q + qdot * dt


class KinematicPlant(Plant):
    """The reference report's kinematic simulation: q <- q + qdot dt."""

    def __init__(self, scene: Scene, q0: np.ndarray, dt: float):
        super().__init__(scene, q0, dt)
        self._q = np.array(q0, dtype=float)

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    def hold(self, q: np.ndarray) -> None:
        self._q = np.array(q, dtype=float)

    def apply(self, qdot: np.ndarray, tick: int) -> None:
        self._q = integrate(self._q, qdot, self.dt)


class DynamicPlant(Plant):
    """MuJoCo physics through the scene's position actuators.

    The command is integrated into position targets, q* <- q* + qdot dt (clipped to each
    actuator's control range) and, where the scene has velocity servos, also fed forward to
    them; MuJoCo steps the arm's dynamics (masses, servo stiffness
    and damping, joint armature and friction, gravity with the bodies' compensation, contact)
    at its own timestep, several substeps per control tick. Every arm-obstacle contact that
    begins is an event.
    """

    def __init__(self, scene: Scene, q0: np.ndarray, dt: float):
        super().__init__(scene, q0, dt)
        model = scene.model
        self.data = mujoco.MjData(model)
        self.data.qpos[:] = q0
        nv = scene.nv
        if model.nu < nv:
            raise ConfigError(
                "<arguments>",
                "plant",
                f"dynamic simulation needs a position actuator per joint; the scene has {model.nu}",
            )
        self._velocity_servos = model.nu >= 2 * nv  # then actuators nv..2nv-1 take qdot
        self.data.ctrl[:nv] = q0
        mujoco.mj_forward(model, self.data)
        try:
            self.substeps = substeps(dt, model.opt.timestep)
        except ValueError as exc:
            raise ConfigError("<arguments>", "dt", str(exc)) from None
        self.target = np.array(q0, dtype=float)
        self._arm = set(int(g) for g in scene.arm_geom_ids)
        self._obstacles = {int(g): name for name, g in scene.obstacle_ids.items()}
        self._touching: set[tuple[int, int]] = set()
        self._unstable = 0

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos.copy()

    def hold(self, q: np.ndarray) -> None:
        self.data.qpos[:] = q
        self.data.qvel[:] = 0.0
        self.target = np.array(q, dtype=float)

    def apply(self, qdot: np.ndarray, tick: int) -> None:
        model, data, nv = self.scene.model, self.data, self.scene.nv
        low, high = model.actuator_ctrlrange[:nv, 0], model.actuator_ctrlrange[:nv, 1]
        self.target = np.clip(integrate(self.target, qdot, self.dt), low, high)
        data.ctrl[:nv] = self.target
        if self._velocity_servos:
            data.ctrl[nv : 2 * nv] = qdot
        touching: set[tuple[int, int]] = set()
        for _ in range(self.substeps):
            mujoco.mj_step(model, data)
            for contact in data.contact[: data.ncon]:
                pair = (int(contact.geom1), int(contact.geom2))
                arm = next((g for g in pair if g in self._arm), None)
                obstacle = next((g for g in pair if g in self._obstacles), None)
                if arm is not None and obstacle is not None:
                    touching.add((arm, obstacle))
        unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if unstable > self._unstable:
            # MuJoCo has reset the state: the physics diverged (far too stiff or fast a command).
            self.events.append(
                Event(tick, tick * self.dt, "simulation_unstable", "physics diverged; MuJoCo reset the state")
            )
            self._unstable = unstable
        for arm, obstacle in sorted(touching - self._touching):
            self.events.append(
                Event(
                    tick, tick * self.dt, "contact", f"{self.scene.geom_name(arm)} touches {self._obstacles[obstacle]}"
                )
            )
        self._touching = touching


PLANTS: dict[str, type[Plant]] = {"kinematic": KinematicPlant, "dynamic": DynamicPlant}
