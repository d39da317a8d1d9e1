"""What the command line tells a user: the description, examples per subcommand, the list of
shipped experiments and a controller type's defaults as YAML (kept apart from cli.py's
dispatch so that help text and commands change independently)."""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
from pathlib import Path

DESCRIPTION = """\
Compare ways of controlling a redundant arm on the same scenario, with numbers: the classic
pseudoinverse null-space law against QP differential-IK controllers with a task hierarchy
(mink + MuJoCo, solved by OSQP every tick), on a UFactory xArm 7 that tracks a line between two
cylinders. `run` simulates every controller of an experiment (YAML, or a shipped one by name:
see `qp-redundancy experiments`) and writes a results folder (metrics.json, CSV time series,
plots, summary.md, report.md); `sweep` varies parameters, `benchmark` runs random scenes;
`render` and `replay` show the recorded motion; `defaults TYPE` prints a controller's
parameters ready to paste."""

EXAMPLES: dict[str, str] = {
    "": """\
examples:
  qp-redundancy run compare                  # the main comparison, results in results/compare/
  qp-redundancy experiments                  # the shipped experiments, one line each
  qp-redundancy defaults hierarchical_qp     # every parameter of a controller type, as YAML
  qp-redundancy run --help                   # the options of one command""",
    "run": """\
examples:
  qp-redundancy run compare                          # a shipped experiment, by name
  qp-redundancy run my_experiment.yaml -v            # also every arrival at PA / PB and every event
  qp-redundancy run compare --set periods=3 --set controllers.weighted_qp.damping=1e-3
  qp-redundancy run long_horizon -q --out /tmp/long  # only errors and the results folder
  qp-redundancy run compare --render                 # also results/compare/replay.mp4""",
    "render": """\
examples:
  qp-redundancy render results/compare                              # every controller, one after another
  qp-redundancy render results/compare --side-by-side --seconds 4   # controllers side by side, 4 s
  qp-redundancy render results/compare --frame 3.0 --controller pinv_midpoint \\
      --controller hierarchical_qp --out compare.png                # one instant as a PNG""",
    "replay": """\
examples:
  qp-redundancy replay results/compare                              # every controller in turn
  qp-redundancy replay results/compare --controller hierarchical_qp --speed 0.5""",
    "sweep": """\
examples:
  qp-redundancy sweep sweep_qp_weights                   # a shipped sweep, by name
  qp-redundancy sweep my_sweep.yaml --workers 2 --set periods=3
  qp-redundancy sweep sweep_qp_weights --force           # recompute the points already cached""",
    "benchmark": """\
examples:
  qp-redundancy benchmark benchmark_random                     # 200 random scenes, every controller
  qp-redundancy benchmark benchmark_random --set periods=1 --workers 2
  qp-redundancy benchmark benchmark_random --engine ray        # on a local Ray instance (extra: ray)""",
    "report": """\
examples:
  qp-redundancy report results/compare          # rewrite results/compare/report.md
  qp-redundancy report results/sweep_qp_weights""",
    "bench": """\
examples:
  qp-redundancy bench                           # tick times of the comparison's controllers
  qp-redundancy bench compare --ticks 500 --json bench.json
  qp-redundancy bench --components --skip-memory  # also where one QP tick's time goes""",
    "experiments": """\
examples:
  qp-redundancy experiments                     # then: qp-redundancy run NAME (or sweep NAME)""",
    "defaults": """\
examples:
  qp-redundancy defaults weighted_qp                 # every parameter of the weighted QP
  qp-redundancy defaults pseudoinverse --name mine >> my_experiment.yaml   # then indent under controllers:""",
}


def subcommand(commands: argparse._SubParsersAction, name: str, help_text: str) -> argparse.ArgumentParser:
    """A subparser with its examples as epilog, printed as written."""
    return commands.add_parser(
        name,
        help=help_text,
        description=help_text[0].upper() + help_text[1:] + ".",
        epilog=EXAMPLES.get(name),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def first_sentence(path: Path) -> str:
    """The first sentence of the comment block that opens a YAML file ('' if none)."""
    comment = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        comment.append(line.lstrip("#").strip())
    text = " ".join(comment)
    match = re.match(r"(.+?\.)(\s|$)", text)
    return match.group(1) if match else text


def experiments_listing(experiments: dict[str, Path], width: int = 100) -> str:
    """Each shipped experiment: its name, the command that runs it and its first sentence."""
    lines = []
    for name, path in experiments.items():
        text = path.read_text()
        command = "benchmark" if "\nsample:" in text else "sweep" if "\nbase:" in text else "run"
        head = f"{name:<18} {command:<9}"
        wrapped = textwrap.wrap(first_sentence(path), width - len(head) - 1) or [""]
        lines.append(f"{head} {wrapped[0]}")
        lines += [" " * (len(head) + 1) + rest for rest in wrapped[1:]]
    lines += ["", "run one with the command beside its name: qp-redundancy run NAME, sweep NAME or benchmark NAME"]
    return "\n".join(lines)


def _short_lists_dumper() -> type:
    """A YAML dumper that writes mappings as blocks and lists of scalars inline ([ee])."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    def represent_list(dumper: yaml.SafeDumper, items: list[object]) -> yaml.Node:
        flow = all(not isinstance(i, (dict, list)) for i in items) or all(isinstance(i, list) for i in items)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", items, flow_style=flow)

    Dumper.add_representer(list, represent_list)
    return Dumper


def controller_defaults_yaml(type_name: str, name: str | None = None) -> str:
    """Every parameter of controller type ``type_name`` at its default, as a YAML entry of an
    experiment's ``controllers:`` mapping (it loads back as the same controller).

    Raises:
        ConfigError: an unknown controller type (the known ones are listed).
    """
    import yaml

    from .control.controllers import CONTROLLER_TYPES
    from .control.params import plain
    from .harness.results.folders import check_plain_name

    cls = CONTROLLER_TYPES.lookup(type_name, "defaults", "TYPE")
    if name is not None:
        check_plain_name(name, "defaults", "--name")  # the name an experiment would refuse
    params = cls.parse_params({}, "defaults", type_name)
    body = {"type": cls.type_name, **plain(params)}
    # Left out: its default is the experiment's own top-level velocity_limit, which a value
    # pasted here would override without a word.
    inherited = body.pop("velocity_limit", None) is not None
    module = sys.modules[cls.__module__].__doc__ or ""
    summary = " ".join(module.split()).split(". ")[0].rstrip(".")
    header = [
        f"# {cls.type_name}: every parameter at its default (qp-redundancy defaults {cls.type_name}).",
        f"# {summary}." if summary else "",
        "# Paste under `controllers:` of an experiment file and keep only the keys you change.",
        "# velocity_limit (rad/s) is left out: by default the experiment's own." if inherited else "",
    ]
    text = yaml.dump({name or cls.type_name: body}, Dumper=_short_lists_dumper(), sort_keys=False)
    return "\n".join(line for line in header if line) + "\n" + text
