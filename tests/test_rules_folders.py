"""The rules that keep a user's data: where results may be written, how a finished run is
committed, what signals do, and the hygiene of the processes and files the tool creates.

Each test is one instance of a rule; the rule, not the instance, is what is asserted:
nothing outside a results folder changes, a refused write changes nothing, a committed run
is whole, a signal never loses a finished run nor leaves a staging folder behind.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qp_redundancy.cli import main
from qp_redundancy.errors import ResultsError
from qp_redundancy.harness.results.folders import PREVIOUS, commit_folder, is_results_folder
from tests.helpers import ROOT
from tests.reliability_helpers import quick_config, tree, write_config

CLI = [sys.executable, "-m", "qp_redundancy.cli"]


def run(args: list[str], capsys) -> tuple[int, str]:
    code = main(args)
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str) -> None:
    assert code == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1, err


# --- class 1: the tool writes only into a new, empty or results folder -------------------


@pytest.mark.parametrize(
    "occupant",
    [
        "user_file",
        "user_folder_of_configs",
        "a_file_not_a_folder",
        "working_folder",
        "parent_of_working_folder",
        "user_folder_with_result_like_names",
    ],
)
def test_out_never_touches_a_folder_it_did_not_create(tmp_path, capsys, monkeypatch, occupant) -> None:
    work = tmp_path / "work"
    (work / "docs" / "thesis").mkdir(parents=True)
    (work / "docs" / "thesis" / "thesis.tex").write_text("x")
    (work / "configs").mkdir()
    (work / "configs" / "compare.yaml").write_text("name: mine\n")
    (work / "notes.txt").write_text("notes")
    # Only names the tool writes, but a metrics.json of the user's own: not a results folder.
    (work / "figures").mkdir()
    (work / "figures" / "metrics.json").write_text('{"mine": 1}')
    (work / "figures" / "fig1.png").write_text("x")
    (work / "figures" / "summary.md").write_text("# my notes")
    monkeypatch.chdir(work)
    config = write_config(tmp_path, quick_config())
    out = {
        "user_file": "docs/thesis",
        "user_folder_of_configs": "configs",
        "a_file_not_a_folder": "notes.txt",
        "working_folder": ".",
        "parent_of_working_folder": "..",
        "user_folder_with_result_like_names": "figures",
    }[occupant]
    before = tree(tmp_path)
    code, err = run(["run", str(config), "--out", out, "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert tree(tmp_path) == before  # not one file added, changed or removed


@pytest.mark.parametrize("name", [".", "", "..", "../experiments", "/tmp/escape", "a/b", "x" * 300, ".hidden"])
def test_names_that_are_not_plain_folder_names_are_refused(tmp_path, capsys, monkeypatch, name) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results" / "earlier").mkdir(parents=True)
    (tmp_path / "results" / "earlier" / "keep.txt").write_text("keep")
    before = tree(tmp_path)
    code, err = run(["run", str(write_config(tmp_path, quick_config(name=name))), "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert ": name: expected a plain name" in err
    assert tree(tmp_path) == {**before, "exp.yaml": (tmp_path / "exp.yaml").read_bytes()}


@pytest.mark.parametrize("name", ["a/b", "..", "", "y" * 300])
def test_controller_names_must_be_plain_names_too(tmp_path, capsys, name) -> None:
    config = quick_config(controllers={name: {"type": "pseudoinverse"}})
    code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(code, err)
    assert not (tmp_path / "o").exists()


def test_a_rerun_replaces_a_results_folder_and_keeps_the_run_before(tmp_path, capsys) -> None:
    out = tmp_path / "empty"
    out.mkdir()  # an empty folder is accepted
    for k1 in (100, 120, 140):
        config = quick_config(controllers={"pinv": {"type": "pseudoinverse", "k1": k1}})
        code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(out), "--quiet"], capsys)
        assert code == 0, err
    gains = [
        json.loads((f / "metrics.json").read_text())["config"]["controllers"]["pinv"]["k1"]
        for f in (out, out / PREVIOUS)
    ]
    assert gains == [140, 120]
    assert is_results_folder(out) and is_results_folder(out / PREVIOUS)
    assert not (out / PREVIOUS / PREVIOUS).exists()  # only the run before is kept
    # A folder an older version wrote (no marker, the tool's metrics.json) is still replaced.
    (out / ".qp-redundancy-results").unlink()
    assert is_results_folder(out)
    (out / "metrics.json").write_text('{"controllers": {}}')
    assert not is_results_folder(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "exp.yaml"]  # no staging left


# --- class 2: a finished run is committed in one step; signals and concurrency ------------


def _fill(tag: str):
    def fill(folder: Path) -> None:
        (folder / "summary.md").write_text(tag)
        (folder / "metrics.json").write_text(json.dumps({"tag": tag}))

    return fill


def _commit_at(out: str, tag: str, start: float) -> None:
    time.sleep(max(0.0, start - time.time()))
    commit_folder(Path(out), _fill(tag))


def test_concurrent_commits_to_one_folder_never_lose_a_run(tmp_path) -> None:
    context = multiprocessing.get_context("fork")
    out = tmp_path / "out"
    for round_ in range(25):
        start = time.time() + 0.05
        tags = [f"{round_}a", f"{round_}b"]
        workers = [context.Process(target=_commit_at, args=(str(out), tag, start)) for tag in tags]
        for w in workers:
            w.start()
        for w in workers:
            w.join(timeout=30)
            assert w.exitcode == 0
        kept = {(out / "summary.md").read_text(), (out / PREVIOUS / "summary.md").read_text()}
        assert kept == set(tags), f"round {round_}: {kept}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_signal_during_the_commit_waits_until_the_run_is_in_place(tmp_path, monkeypatch) -> None:
    from qp_redundancy.harness.results import folders

    out = tmp_path / "out"
    commit_folder(out, _fill("old"))
    real = folders._exchange

    def exchange_after_a_signal(a: Path, b: Path) -> bool:
        os.kill(os.getpid(), signal.SIGTERM)  # arrives between the checks and the swap
        os.kill(os.getpid(), signal.SIGINT)
        return real(a, b)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(folders, "_exchange", exchange_after_a_signal)
    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        with pytest.raises(KeyboardInterrupt):  # delivered, but only once the run is in place
            commit_folder(out, _fill("new"))
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert (out / "summary.md").read_text() == "new" and (out / PREVIOUS / "summary.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_interrupt_while_writing_removes_the_staging_folder_and_keeps_the_old_run(tmp_path) -> None:
    out = tmp_path / "out"
    commit_folder(out, _fill("old"))

    def interrupted(folder: Path) -> None:
        (folder / "half.csv").write_text("t,q1\n0,")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        commit_folder(out, interrupted)
    assert (out / "summary.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_results_folder_holding_an_input_of_the_run_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    config = write_config(tmp_path, quick_config())
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    inside = out / "my_experiment.yaml"  # the user keeps the experiment beside its results
    inside.write_text(config.read_text())
    before = tree(out)
    code, err = run(["run", str(inside), "--out", str(out), "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert "my_experiment.yaml, which this command reads" in err, err
    assert tree(out) == before


def test_a_results_folder_holding_the_users_files_is_not_replaced(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    config = str(write_config(tmp_path, quick_config()))
    assert main(["run", config, "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    (out / "notes.txt").write_text("mine")  # kept beside the results
    before = tree(out)
    code, err = run(["run", config, "--out", str(out), "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert "files the tool did not write (notes.txt)" in err and tree(out) == before, err


def test_results_are_not_written_inside_another_results_folder(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    config = str(write_config(tmp_path, quick_config()))
    assert main(["run", config, "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    before = tree(out)
    code, err = run(["run", config, "--out", str(out / "sub"), "--quiet"], capsys)  # moved at out's re-run
    assert_one_line_error(code, err)
    assert "inside the results folder" in err and tree(out) == before, err


def test_an_interrupt_while_a_folder_is_taken_lets_its_lock_go(tmp_path, monkeypatch) -> None:
    import contextlib

    from qp_redundancy.harness.results import folders, locks

    @contextlib.contextmanager
    def interrupted_at_the_end():  # Ctrl-C held back during the set-up, raised at its end
        yield
        raise KeyboardInterrupt

    monkeypatch.setattr(folders, "held_signals", interrupted_at_the_end)
    with pytest.raises(KeyboardInterrupt):
        with folders.writing_in(tmp_path / "k", "sweep"):
            pass
    assert not locks.held(tmp_path / "k")


def test_a_folder_a_sweep_is_writing_in_is_refused_to_every_other_command(tmp_path, capsys) -> None:
    out = tmp_path / "busy"
    holder = (
        "import sys; from qp_redundancy.harness.results.folders import writing_in\n"
        f"with writing_in({str(out)!r}, 'sweep'):\n    print('ready', flush=True); sys.stdin.read()\n"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", holder], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "ready"
        config = str(write_config(tmp_path, quick_config()))
        before = tree(out)
        for args in (["run", config, "--quiet"], ["sweep", str(ROOT / "experiments" / "sweep_qp_weights.yaml")]):
            code, err = run([*args, "--out", str(out)], capsys)
            assert_one_line_error(code, err)
            assert "in use" in err, err
        code, err = run(["report", str(out)], capsys)  # the sweep's own report would replace it
        assert_one_line_error(code, err)
        assert "in use" in err, err
        assert tree(out) == before  # the sweep's folder is left as it is
    finally:
        process.communicate("")
    assert main(["run", config, "--out", str(out), "--quiet"]) == 0  # free again: replaced as usual
    assert (out / PREVIOUS / ".qp-redundancy-results").is_file()

    # A run that began before the sweep took the folder keeps its results beside it.
    later = tmp_path / "later"
    holders: list[subprocess.Popen] = []

    def fill_while_a_sweep_starts(staging: Path) -> None:
        (staging / "metrics.json").write_text("{}")
        script = holder.replace(repr(str(out)), repr(str(later)))
        holders.append(
            subprocess.Popen(
                [sys.executable, "-c", script], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
            )
        )
        assert holders[0].stdout is not None and holders[0].stdout.readline().strip() == "ready"

    try:
        with pytest.raises(ResultsError, match="a sweep or benchmark began writing there"):
            commit_folder(later, fill_while_a_sweep_starts)
    finally:
        holders[0].communicate("")
    assert sorted(p.name for p in later.iterdir()) == [".qp-redundancy-results"]  # the sweep's, untouched
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("later.unsaved-")]
    assert len(kept) == 1 and (kept[0] / "metrics.json").is_file()


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def test_sigterm_during_a_run_keeps_what_finished_and_leaves_no_staging(tmp_path) -> None:
    config = quick_config(
        periods=400, controllers={"pinv": {"type": "pseudoinverse"}, "qp": {"type": "weighted_qp"}}, trajectory={}
    )
    path = write_config(tmp_path, config)
    process = _start(["run", str(path), "--out", "out"], tmp_path)
    time.sleep(4.0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "Traceback" not in err
    document = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert document["partial"] is True and document["controllers"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.yaml", "out"]


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found += [int(c) for c in text]
    return found


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
def test_sigterm_to_a_sweep_ends_its_workers(tmp_path) -> None:
    base = quick_config(periods=60, trajectory={}, controllers={"qp": {"type": "weighted_qp"}})
    write_config(tmp_path, base, "base.yaml")
    sweep = {"name": "s", "base": "base.yaml", "grid": {"controllers.qp.damping": [1e-4, 2e-4, 3e-4, 4e-4]}}
    path = write_config(tmp_path, sweep, "sweep.yaml")
    process = _start(["sweep", str(path), "--out", "out", "--workers", "2"], tmp_path)
    deadline = time.time() + 60
    workers: list[int] = []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.2)
        workers = [c for c in _children(process.pid)]
    assert workers, "the sweep started no worker"
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    assert "Traceback" not in err
    time.sleep(0.5)
    alive = [
        w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]
    ]
    assert not alive, f"workers still running: {alive}"


# --- class 6: process hygiene -----------------------------------------------------------


@pytest.mark.parametrize("backend", ["osmesa", "bogus", "EGL "])
def test_an_unusable_mujoco_gl_breaks_only_rendering(tmp_path, backend) -> None:
    env = {**os.environ, "MUJOCO_GL": backend}
    for args in (["--help"], ["experiments"]):
        done = subprocess.run([*CLI, *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    if backend.strip().lower() == "egl":
        return
    done = subprocess.run([*CLI, "render", str(tmp_path)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr  # no results: says so first


@pytest.mark.parametrize("backend", ["glfw", "glx"])
def test_a_gl_backend_without_a_display_is_one_line_before_the_run(tmp_path, backend) -> None:
    """GLFW warns on stderr before it fails; the command prints its own line only."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")} | {"MUJOCO_GL": backend}
    config = write_config(tmp_path, quick_config())
    args = [*CLI, "run", str(config), "--render", "--out", str(tmp_path / "out"), "--quiet"]
    done = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert "OpenGL" in done.stderr and not (tmp_path / "out").exists()


def test_out_given_a_symbolic_link_is_refused_for_what_it_is(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "empty")
    assert main(["run", str(write_config(tmp_path, quick_config())), "--out", str(tmp_path / "link"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "is a symbolic link" in err and err.count("\n") == 1, err
    assert not any((tmp_path / "empty").iterdir())


def test_results_follow_the_umask_and_report_keeps_a_files_mode(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    old = os.umask(0o027)
    try:
        code, err = run(["run", str(write_config(tmp_path, quick_config())), "--out", str(out), "--quiet"], capsys)
    finally:
        os.umask(old)
    assert code == 0, err
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    assert {stat.S_IMODE(p.stat().st_mode) for p in out.iterdir() if p.is_file()} == {0o640}
    (out / "report.md").chmod(0o644)
    assert main(["report", str(out)]) == 0
    assert stat.S_IMODE((out / "report.md").stat().st_mode) == 0o644


def test_mujoco_warnings_become_events_and_no_log_file_appears(tmp_path, monkeypatch) -> None:
    import numpy as np

    from qp_redundancy.control.controllers.base import Controller
    from qp_redundancy.control.scene import Scene
    from qp_redundancy.control.simulate import simulate
    from qp_redundancy.control.trajectory import LineTrajectory

    class Wild(Controller):
        """Commands joint speeds the servos cannot follow: the physics diverges."""

        type_name = "wild_test"

        def __init__(self) -> None:
            super().__init__(0.01, params=object())

        def reset(self, scene, q0) -> None:
            pass

        def __call__(self, state, reference):
            return np.full(7, 1e12)

    monkeypatch.chdir(tmp_path)
    scene = Scene.load(ROOT / "scenes" / "xarm7_obstacles.xml")
    trajectory = LineTrajectory.for_periods([0.617, -0.2, 0.199], [0.617, 0.2, 0.199], 0, leg_time=0.2)
    log = simulate(scene, Wild(), trajectory, 0.01, plant="dynamic")
    kinds = {e.kind for e in log.events}
    assert "mujoco_warning" in kinds, kinds
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_at_start_up_prints_no_traceback(tmp_path) -> None:
    for delay in (0.1, 0.2, 0.4, 0.8):
        process = _start(["run", "compare", "--set", "periods=1", "--out", "o", "--quiet"], tmp_path)
        time.sleep(delay)
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=60)
        assert "Traceback" not in err and err.count("\n") <= 2, (delay, err)
        assert process.returncode in (0, 130, -signal.SIGINT), (delay, err)  # 0: it had finished
        assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_a_results_folder_of_an_older_version_is_recognised_by_its_files_and_record(tmp_path, capsys) -> None:
    config = str(write_config(tmp_path, quick_config()))
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    for name in ("metrics.json", "summary.md", "timeseries_pinv.csv", "ee_error.png"):
        (legacy / name).write_text("old")
    # The tool's names, but a metrics.json the tool did not write: the user's, left alone.
    code, err = run(["run", config, "--out", str(legacy), "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert (legacy / "summary.md").read_text() == "old" and not (legacy / PREVIOUS).exists()
    (legacy / "metrics.json").write_text(json.dumps({"controllers": {}, "provenance": {"version": "0.1.0"}}))
    assert main(["run", config, "--out", str(legacy), "--quiet"]) == 0
    assert (legacy / PREVIOUS / "summary.md").read_text() == "old"
    capsys.readouterr()
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "metrics.json").write_text("{}")
    (mixed / "thesis.tex").write_text("mine")
    code, err = run(["run", config, "--out", str(mixed), "--quiet"], capsys)
    assert_one_line_error(code, err)
    assert sorted(p.name for p in mixed.iterdir()) == ["metrics.json", "thesis.tex"]
