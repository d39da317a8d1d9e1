"""The README's Python example runs as written."""

from __future__ import annotations

import os
import re

import numpy as np

from tests.helpers import ROOT


def test_readme_python_example_runs(capsys) -> None:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    assert len(blocks[0].strip().splitlines()) <= 12
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        namespace: dict = {}
        exec(compile(blocks[0], "README.md", "exec"), namespace)
    finally:
        os.chdir(cwd)
    assert "final joint positions:" in capsys.readouterr().out
    assert namespace["controller"].events == []
    assert np.all(np.isfinite(namespace["q"]))


def test_readme_yaml_examples_are_valid(tmp_path) -> None:
    import yaml

    from qp_redundancy.harness.config import experiment_from_dict
    from qp_redundancy.harness.sweep import load_sweep

    text = (ROOT / "README.md").read_text()
    experiment_block, sweep_block, *others = re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
    experiment = experiment_from_dict(yaml.safe_load(experiment_block), "README.md", ROOT)
    assert experiment.controllers["qp"].params.levels[0] == ["keep_red"]
    assert experiment.controllers["qp"].params.tasks["ee"].gain == 30
    sweep = yaml.safe_load(sweep_block)
    sweep["base"] = str(ROOT / "experiments" / sweep["base"])
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    assert len(load_sweep(tmp_path / "sweep.yaml").points) == 10
    for block in others:
        document = yaml.safe_load(block)
        if "sample" in document:  # a benchmark suite: drawn and screened (a few scenes)
            from qp_redundancy.harness.benchmark import load_suite

            document.update(base=str(ROOT / "experiments" / document["base"]), scenes=3)
            (tmp_path / "suite.yaml").write_text(yaml.safe_dump(document))
            assert len(load_suite(tmp_path / "suite.yaml").scenes) == 3
            continue
        experiment_from_dict(document, "README.md", ROOT)
