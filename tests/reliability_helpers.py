"""Small experiments and scene copies for the reliability rules' tests."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from tests.helpers import ROOT

SCENES = ROOT / "scenes"


def quick_config(**changes: object) -> dict:
    """One pseudoinverse controller for one short period (61 ticks): fast to run."""
    config: dict = {
        "name": "quick",
        "scene": str(SCENES / "xarm7_obstacles.xml"),
        "periods": 1,
        "trajectory": {"leg_time": 0.2, "blend": 0.1},
        "controllers": {"pinv": {"type": "pseudoinverse"}},
    }
    config.update(changes)
    if "robot" in changes:  # the robot block's model is the scene
        del config["scene"]
    return config


def write_config(folder: Path, config: dict, name: str = "exp.yaml") -> Path:
    path = Path(folder) / name
    path.write_text(yaml.safe_dump(config))
    return path


def scene_copy(folder: Path, arm_edit=None, obstacles_edit=None) -> Path:
    """The reference scene copied into ``folder`` (both MJCF files), each text edited by the
    given function; returns the path of the copy of xarm7_obstacles.xml."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    arm = (SCENES / "xarm7.xml").read_text()
    obstacles = (SCENES / "xarm7_obstacles.xml").read_text()
    (folder / "xarm7.xml").write_text(arm_edit(arm) if arm_edit else arm)
    path = folder / "xarm7_obstacles.xml"
    path.write_text(obstacles_edit(obstacles) if obstacles_edit else obstacles)
    return path


def without_actuators(text: str) -> str:
    return re.sub(r"<actuator>.*?</actuator>", "", text, flags=re.S)


def red_radius(radius: float):
    def edit(text: str) -> str:
        return re.sub(r'(name="obstacle_red"[^>]*size=")[0-9.]+', rf"\g<1>{radius}", text, flags=re.S)

    return edit


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes (to show nothing outside changed)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}
