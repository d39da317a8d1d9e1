"""Fuzzing: random valid and invalid configurations never end the CLI in a traceback."""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qp_redundancy.cli import main
from tests.helpers import ROOT

BASE = {
    "name": "fuzz",
    "scene": str(ROOT / "scenes" / "xarm7_obstacles.xml"),
    "dt": 0.01,
    "periods": 1,
    "trajectory": {"pa": [0.617, -0.2, 0.199], "pb": [0.617, 0.2, 0.199], "leg_time": 0.2, "blend": 0.1},
    "obstacles": {"obstacle_red": {"pos": [0.3, 0.2, 0.4], "radius": 0.05}},
    "controllers": {
        "pinv": {"type": "pseudoinverse", "k1": 150, "criterion": "midpoint"},
        "qp": {
            "type": "hierarchical_qp",
            "damping": 1e-4,
            "tasks": {"ee": {"gain": 50}},
            "levels": [["ee"], ["avoid_red", "avoid_green"], ["posture"]],
        },
    },
}
PATHS = [
    ("name",),
    ("scene",),
    ("dt",),
    ("periods",),
    ("velocity_limit",),
    ("trajectory",),
    ("trajectory", "pa"),
    ("trajectory", "leg_time"),
    ("trajectory", "blend"),
    ("trajectory", "start"),
    ("obstacles",),
    ("obstacles", "obstacle_red"),
    ("obstacles", "obstacle_red", "pos"),
    ("obstacles", "obstacle_red", "radius"),
    ("obstacles", "obstacle_blue"),
    ("controllers",),
    ("controllers", "pinv"),
    ("controllers", "pinv", "type"),
    ("controllers", "pinv", "k1"),
    ("controllers", "pinv", "criterion"),
    ("controllers", "qp", "levels"),
    ("controllers", "qp", "tasks"),
    ("controllers", "qp", "tasks", "ee"),
    ("controllers", "qp", "tasks", "ee", "cost"),
    ("controllers", "qp", "collision_limit"),
    ("controllers", "qp", "solver"),
    ("controllers", "qp", "damping"),
    ("controllers", "qp", "tasks", "avoid_red", "obstacle"),
    ("controllers", "qp", "tasks", "new", "type"),
    ("controllers", "qp", "solver_settings"),
    ("controllers", "qp", "solver_settings", "rho"),
    ("controllers", "qp", "solver_settings", "alpha"),
    ("controllers", "qp", "solver_settings", "max_iter"),
    ("controllers", "qp", "solver_settings", "eps_abs"),
    ("controllers", "qp", "velocity_limit"),
    ("simulation",),
    ("obstacles", "obstacle_red", "motion"),
    ("obstacles", "obstacle_red", "motion", "type"),
    ("obstacles", "obstacle_red", "motion", "frequency"),
    ("obstacles", "obstacle_red", "motion", "axis"),
    ("unknown_key",),
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from([-1, 0, 1, 2, 3]),
    st.sampled_from([-0.5, 0.0, 1e-3, 0.01, 0.1, 0.3, 0.5, 1.0, float("nan"), float("inf")]),
    st.sampled_from([1e308, 1e-300, -1e-300, 2.5, 4000]),
    st.sampled_from(["", "midpoint", "obstacle", "osqp", "weighted_qp", "ee", "obstacle_red", "x" * 5]),
    st.sampled_from(["dynamic", "kinematic", "sinusoid", "constant_velocity", "waypoints", "daqp", "a/b", ".."]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(
            st.sampled_from(["type", "pos", "a", "ee", "axis", "amplitude", "velocity"]), inner, max_size=3
        ),
    ),
    max_leaves=6,
)
mutation = st.tuples(st.sampled_from(["set", "delete"]), st.sampled_from(PATHS), values)


def mutate(config: dict, changes) -> dict:
    config = copy.deepcopy(config)
    for action, path, value in changes:
        node = config
        for part in path[:-1]:
            if not isinstance(node, dict):
                break
            node = node.setdefault(part, {}) if isinstance(node.get(part), dict) or part not in node else node[part]
        if not isinstance(node, dict):
            continue
        if action == "delete":
            node.pop(path[-1], None)
        else:
            node[path[-1]] = value
    return config


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=st.lists(mutation, max_size=3), raw_text=st.one_of(st.none(), st.text(max_size=40)))
def test_cli_never_ends_in_a_traceback(tmp_path, capsys, changes, raw_text) -> None:
    folder = Path(tempfile.mkdtemp(dir=tmp_path))  # tmp_path is shared by every example
    path = folder / "fuzz.yaml"
    if raw_text is not None and not changes:
        path.write_text(raw_text)  # arbitrary text, usually not an experiment at all
    else:
        path.write_text(yaml.safe_dump(mutate(BASE, changes), allow_unicode=True))
    out = folder / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code in (0, 2), err  # 1 would be an internal error
    if code == 2:
        assert err.startswith("error: ") and err.count("\n") == 1, err
        assert not out.exists()
    else:
        assert json.loads((out / "metrics.json").read_text())["controllers"]


# --- output folders: whatever is at --out, nothing outside a results folder changes ------

OCCUPANTS = ["missing", "empty", "file", "user_folder", "results_folder", "results_folder_with_user_file"]
OUT_NAMES = ["out", ".", "..", "/", "out/deeper/still", "a/../out", "user.txt/x"]


def _occupy(work: Path, occupant: str) -> None:
    out = work / "out"
    if occupant == "empty":
        out.mkdir()
    elif occupant == "file":
        out.write_text("mine")
    elif occupant == "user_folder":
        out.mkdir()
        (out / "thesis.tex").write_text("mine")
    elif occupant.startswith("results_folder"):
        out.mkdir()
        (out / ".qp-redundancy-results").touch()
        (out / "metrics.json").write_text("{}")
        if occupant.endswith("user_file"):
            (out / "notes.txt").write_text("mine")


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(occupant=st.sampled_from(OCCUPANTS), out_name=st.sampled_from(OUT_NAMES))
def test_out_folders_never_lose_data(tmp_path, capsys, monkeypatch, occupant, out_name) -> None:
    root = Path(tempfile.mkdtemp(dir=tmp_path))
    work = root / "work"
    work.mkdir()
    (work / "user.txt").write_text("mine")
    _occupy(work, occupant)
    config = BASE | {"controllers": {"pinv": BASE["controllers"]["pinv"]}}
    (root / "fuzz.yaml").write_text(yaml.safe_dump(config))
    monkeypatch.chdir(work)
    before = _tree(root)
    code = main(["run", str(root / "fuzz.yaml"), "--out", out_name, "--quiet"])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    after = _tree(root)
    if code == 2:
        assert err.startswith("error: ") and err.count("\n") == 1, err
        assert after == before
        return
    target = (work / out_name).resolve()
    assert (target / ".qp-redundancy-results").is_file() and json.loads((target / "metrics.json").read_text())
    inside = str(target.relative_to(root)) + "/"
    outside_before = {k: v for k, v in before.items() if not k.startswith(inside)}
    outside_after = {k: v for k, v in after.items() if not k.startswith(inside)}
    assert outside_after == outside_before  # nothing outside the results folder changed
    for name, content in before.items():  # what was inside is kept, in previous/
        if name.startswith(inside):
            kept = inside + "previous/" + name[len(inside) :]
            assert after.get(kept) == content, name


# --- signals: an interrupted run keeps what finished and leaves nothing half-written ------


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(signum=st.sampled_from([signal.SIGINT, signal.SIGTERM]), delay=st.floats(0.2, 5.0))
def test_a_signal_at_any_moment_leaves_whole_results_or_none(tmp_path, signum, delay) -> None:
    work = Path(tempfile.mkdtemp(dir=tmp_path))
    config = BASE | {"periods": 20, "trajectory": {**BASE["trajectory"], "leg_time": 0.5}}
    (work / "fuzz.yaml").write_text(yaml.safe_dump(config))
    process = subprocess.Popen(
        [sys.executable, "-m", "qp_redundancy.cli", "run", "fuzz.yaml", "--out", "out", "--quiet"],
        cwd=work,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    time.sleep(delay)
    if process.poll() is None:
        os.killpg(process.pid, signum)
    _, err = process.communicate(timeout=120)
    assert "Traceback" not in err, err
    assert process.returncode in (0, 128 + signum, -signum), err
    assert sorted(p.name for p in work.iterdir() if p.name != "out") == ["fuzz.yaml"]  # no staging left
    out = work / "out"
    if out.exists():
        document = json.loads((out / "metrics.json").read_text())
        assert document["controllers"] and (out / ".qp-redundancy-results").is_file()
        for name in document["controllers"]:
            assert (out / f"timeseries_{name}.csv").is_file()
