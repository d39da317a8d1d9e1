"""What a user sees: the run's terminal output (default, -q, -v), progress only on a terminal,
--version, the examples of every command's help, `defaults`, re-runs and report provenance."""

from __future__ import annotations

import io
import json
import re
import shlex
import sys

import numpy as np
import pytest
import yaml

from qp_redundancy import __version__
from qp_redundancy.cli import _parser, main
from qp_redundancy.cli_help import EXAMPLES, controller_defaults_yaml
from qp_redundancy.control.controllers import CONTROLLER_TYPES, parse_controller
from qp_redundancy.control.params import plain
from qp_redundancy.harness.config import experiment_from_dict, load_experiment
from qp_redundancy.harness.metrics import trend
from qp_redundancy.harness.progress import Progress
from qp_redundancy.harness.results.tables import DEFINITIONS, SUMMARY_ROWS, _rows
from qp_redundancy.harness.runner import run_experiment
from tests.helpers import ROOT, SCENE

SEED = str(ROOT / "experiments" / "seed_pinv.yaml")


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _run(tmp_path, capsys, *flags: str) -> tuple[int, str, str]:
    code = main(["run", SEED, "--set", "periods=1", "--out", str(tmp_path / "seed"), *flags])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_default_run_prints_outcomes_path_and_the_table_last(tmp_path, capsys) -> None:
    code, out, _ = _run(tmp_path, capsys)
    assert code == 0
    lines = out.rstrip("\n").splitlines()
    assert len(lines) <= 40
    assert "reached PA" not in out and "reached PB" not in out
    assert lines[0].startswith("pinv_midpoint  met the task")
    assert lines[1].startswith("pinv_obstacle  did not meet the task: joint_speed from t = 0.26 s")
    assert lines[2].startswith(f"results written to {tmp_path / 'seed'}/")
    table = lines[lines.index("") + 1 :]
    assert table[0].split("|")[1].strip() == "metric (unit)"
    results = json.loads((tmp_path / "seed" / "metrics.json").read_text())["controllers"]
    assert len(table) == len(_rows(results)) + 2 and table[-1].startswith("| ticks ")
    assert len({len(row) for row in table}) == 1  # aligned: every row equally wide


def test_quiet_prints_only_the_results_path_and_what_it_replaces(tmp_path, capsys) -> None:
    code, out, err = _run(tmp_path, capsys, "-q")
    assert code == 0 and err == ""
    assert out == f"results written to {tmp_path / 'seed'}/\n"
    assert "reached PB at t = 1.00 s" in (tmp_path / "seed" / "summary.md").read_text()
    code, out, err = _run(tmp_path, capsys, "-q")
    assert code == 0 and err == ""
    assert re.fullmatch(
        r"results written to .*/seed/, replacing the run 'seed_pinv' written \S+ \S+ UTC, 2 controller\(s\)\n", out
    )


def test_verbose_adds_every_arrival(tmp_path, capsys) -> None:
    code, out, _ = _run(tmp_path, capsys, "-v")
    assert code == 0
    assert "pinv_midpoint: reached PB at t = 1.00 s: x = 0.617" in out
    assert (tmp_path / "seed" / "summary.md").read_text().strip() in out
    assert out.rstrip().splitlines()[-1].startswith("| ticks ")


@pytest.mark.parametrize("terminal", [True, False])
def test_progress_bar_only_on_a_terminal(terminal) -> None:
    stream = Terminal() if terminal else io.StringIO()
    run_experiment(load_experiment(SEED, ["periods=1"]), Progress(stream=stream))
    shown = stream.getvalue()
    if terminal:
        assert "\r" in shown and "tick" in shown and "ticks in" not in shown  # tqdm bars, then gone
    else:
        assert "\r" not in shown and "\x1b" not in shown
        assert re.findall(r"^(\S+) \(pseudoinverse\): 301 ticks in \d+\.\d s$", shown, re.M) == [
            "pinv_midpoint",
            "pinv_obstacle",
        ]


def test_cli_progress_goes_to_stderr_and_not_with_quiet(tmp_path, capsys, monkeypatch) -> None:
    stream = Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    assert main(["run", SEED, "--set", "periods=1", "--out", str(tmp_path / "seed"), "-q"]) == 0
    assert stream.getvalue() == ""
    assert main(["run", SEED, "--set", "periods=1", "--out", str(tmp_path / "seed")]) == 0
    assert "\r" in stream.getvalue() and "\r" not in capsys.readouterr().out


def test_progress_lines_off_a_terminal() -> None:
    stream = io.StringIO()
    progress = Progress(stream=stream)
    for label in ("a", "b"):
        progress.start(label, 10, "frame")
        progress.update(10)
        progress.finish()
    assert re.fullmatch(r"a: 10 frames in \d\.\d s\nb: 10 frames in \d\.\d s\n", stream.getvalue())


@pytest.mark.parametrize("terminal", [True, False])
def test_job_progress_of_sweeps_and_benchmarks(terminal) -> None:
    from types import SimpleNamespace

    from qp_redundancy.harness.progress import JobProgress

    stream = Terminal() if terminal else io.StringIO()
    report = JobProgress(Progress(stream=stream), "suite", "scene")
    outcome = SimpleNamespace(cached=1, errors={})
    for done in (1, 2, 3):  # the first call counts the cached scene
        report(done, 3, outcome)
    shown = stream.getvalue()
    if terminal:
        assert "\r" in shown and "scene/s" in shown and "cached" not in shown  # a bar, no plain lines
    else:
        assert shown.splitlines() == [f"suite: {k}/3 scenes (1 cached, 0 failed)" for k in (1, 2, 3)]


def test_simulate_reports_progress_every_n_ticks() -> None:
    from qp_redundancy.control.controllers import PseudoinverseController
    from qp_redundancy.control.scene import Scene
    from qp_redundancy.control.simulate import simulate
    from tests.helpers import report_trajectory

    calls: list[tuple[int, int]] = []
    log = simulate(
        Scene.load(SCENE),
        PseudoinverseController(0.01),
        report_trajectory(1),
        0.01,
        on_progress=lambda done, total: calls.append((done, total)),
        progress_every=100,
    )
    assert calls == [(0, 301), (100, 301), (200, 301), (300, 301), (301, 301)] and log.ticks == 301


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"qp-redundancy {__version__}"


def _commands() -> dict[str, object]:
    parser = _parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return dict(action.choices)  # type: ignore[attr-defined]


def _example_lines(text: str) -> list[list[str]]:
    """The command lines of an examples block (continuations joined, comments and redirects cut)."""
    body = text.split("examples:", 1)[1].replace("\\\n", " ")
    out = []
    for line in body.splitlines():
        command = line.split("#", 1)[0].split(">>", 1)[0].strip()
        if command:
            out.append(shlex.split(command))
    return out


def test_every_command_has_examples_that_parse() -> None:
    commands = _commands()
    assert set(commands) <= set(EXAMPLES) and "" in EXAMPLES
    parser = _parser()
    main_help = parser.format_help()
    assert "examples:" in main_help and "Compare ways of controlling a redundant arm" in main_help
    for name, sub in commands.items():
        text = sub.format_help()  # type: ignore[attr-defined]
        examples = _example_lines(text)
        assert examples, name
        for argv in examples:
            assert argv[0] == "qp-redundancy" and argv[1] == name, argv
            if "--help" not in argv:
                parser.parse_args(argv[1:])  # argparse exits (SystemExit) on a wrong example
        for action in sub._actions:  # type: ignore[attr-defined]
            assert action.help, f"{name} {action.dest} has no help"


@pytest.mark.parametrize("type_name", list(CONTROLLER_TYPES))
def test_defaults_load_back_as_the_same_controller(type_name, capsys) -> None:
    assert main(["defaults", type_name, "--name", "pasted"]) == 0
    text = capsys.readouterr().out
    assert text == controller_defaults_yaml(type_name, "pasted")
    document = yaml.safe_load(text)
    cls, params = parse_controller(document["pasted"], "<defaults>", "controllers.pasted")
    assert cls is CONTROLLER_TYPES[type_name]
    assert plain(params) == plain(cls.parse_params({}, "<defaults>", ""))
    experiment = experiment_from_dict(
        {"scene": str(SCENE), "periods": 1, "velocity_limit": 1.0, "controllers": document}, "<defaults>", ROOT
    )  # validated against the scene, as a pasted entry would be
    assert experiment.controllers["pasted"].type == type_name
    # The speed limit is the experiment's, as for an entry that names only its type.
    assert getattr(experiment.controllers["pasted"].params, "velocity_limit", 1.0) == 1.0


def test_defaults_of_an_unknown_type_is_bad_input(capsys) -> None:
    assert main(["defaults", "pseudo_inverse"]) == 2
    err = capsys.readouterr().err
    assert "expected one of" in err and "did you mean 'pseudoinverse'" in err


def test_report_states_command_commit_date_and_every_metric(tmp_path, capsys) -> None:
    _run(tmp_path, capsys, "-q")
    report = (tmp_path / "seed" / "report.md").read_text()
    assert f"- Command: `qp-redundancy run {SEED} --set periods=1 --out {tmp_path / 'seed'} -q`" in report
    commit = re.search(r"^- Commit: (.*)$", report, re.M)
    assert commit and re.fullmatch(
        r"`[0-9a-f]{40}` \((clean working tree|with uncommitted changes)\)|unknown \(not run from a git checkout\)",
        commit.group(1),
    )
    assert re.search(r"^- Run on \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC$", report, re.M)
    results = json.loads((tmp_path / "seed" / "metrics.json").read_text())["controllers"]
    rows = _rows(results)
    assert {key for key, *_ in rows} >= {"ee_error_max_m", "min_clearance_m", "min_clearance_by_obstacle_m"}
    for key, label, *_ in rows:
        assert f"- **{label}**: {DEFINITIONS[key]}." in report
    assert main(["report", str(tmp_path / "seed")]) == 0  # a rewrite keeps the run's provenance
    assert f"- Command: `qp-redundancy run {SEED}" in (tmp_path / "seed" / "report.md").read_text()


def test_every_summary_row_is_defined() -> None:
    assert {key for key, *_ in SUMMARY_ROWS} == set(DEFINITIONS)


def test_trend_is_not_swung_by_one_period() -> None:
    steady = [0.2e-3 + 1e-9 * k for k in range(10)]
    slope, interval = trend(steady)
    assert slope == pytest.approx(1e-9) and interval is not None
    for outlier in (0, 5, 9):  # one period 100 times larger, anywhere
        values = list(steady)
        values[outlier] *= 100
        assert trend(values)[0] == pytest.approx(1e-9, rel=0.5)
    assert np.polyfit(np.arange(10), [v * (100 if k == 0 else 1) for k, v in enumerate(steady)], 1)[0] < -1e-4
    assert trend([1.0]) == (0.0, None) and trend([1.0, 2.0]) == (1.0, None)


def test_trend_is_scipy_theil_sen_to_the_last_digit() -> None:
    """trend() computes scipy.stats.theilslopes itself (to keep scipy.stats out of a run's
    memory): the same slope and interval, bit for bit, with and without tied values."""
    from scipy.stats import theilslopes

    rng = np.random.default_rng(11)
    for trial in range(300):
        n = int(rng.integers(3, 110))
        values = rng.normal(size=n) * 10 ** rng.uniform(-6, 0)
        if trial % 3 == 0:
            values = np.round(values * 1e4) / 1e4  # ties, as equal per-period figures give
        if trial % 10 == 0:
            values[:] = 1e-3
        fit = theilslopes(values, np.arange(n), alpha=0.95)
        assert trend(list(values)) == (float(fit[0]), [float(fit[2]), float(fit[3])])
