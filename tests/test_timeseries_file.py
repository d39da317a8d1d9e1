"""The numpy time-series writer writes the bytes Python's csv module wrote."""

from __future__ import annotations

import numpy as np

from qp_redundancy.control.controllers import WeightedQpController, WeightedQpParams
from qp_redundancy.control.simulate import simulate
from qp_redundancy.control.trajectory import LineTrajectory
from qp_redundancy.harness.results.files import read_timeseries, timeseries_csv, write_timeseries


def test_numpy_writer_is_byte_identical_to_the_csv_module(scene, tmp_path, monkeypatch) -> None:
    from qp_redundancy.harness.results import files

    monkeypatch.setattr(files, "CHUNK_TICKS", 64)  # several chunks, the last one partial
    trajectory = LineTrajectory(np.array([0.617, -0.2, 0.199]), np.array([0.617, 0.2, 0.199]), 1.0, 0.1, legs=2)
    log = simulate(scene, WeightedQpController(0.01, WeightedQpParams()), trajectory, 0.01)
    # Values a writer could format differently: negative zero, tiny, huge, infinite.
    log.qdot[0, :4] = [-0.0, 1e-300, 1.2345678951e17, np.inf]
    path = tmp_path / "timeseries.csv"
    write_timeseries(path, log)
    assert path.read_bytes() == timeseries_csv(log).encode()
    columns = read_timeseries(path)
    np.testing.assert_allclose(columns["q1"], log.q[:, 0], rtol=1e-8)
