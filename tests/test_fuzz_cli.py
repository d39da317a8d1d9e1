"""Fuzzing: random valid and invalid configurations never end the CLI in a traceback."""

from __future__ import annotations

import copy
import json
import tempfile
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
    ("unknown_key",),
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from([-1, 0, 1, 2, 3]),
    st.sampled_from([-0.5, 0.0, 1e-3, 0.01, 0.1, 0.3, 0.5, 1.0, float("nan"), float("inf")]),
    st.sampled_from(["", "midpoint", "obstacle", "osqp", "weighted_qp", "ee", "obstacle_red", "x" * 5]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["type", "pos", "a", "ee"]), inner, max_size=3)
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
