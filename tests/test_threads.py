"""Thread pinning: the count is honoured by every runtime, recorded, and each count reproduces."""

from __future__ import annotations

import json

import numba
import pytest
import torch
from threadpoolctl import threadpool_info

from layoutopt.cli import main
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init import cube_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.surface import shapes
from layoutopt.threads import set_threads


@pytest.fixture(autouse=True)
def one_thread_after():
    yield
    set_threads(1)


def history_without_times(emb, threads: int) -> list[dict]:
    set_threads(threads)
    opt = Optimizer(emb, OptimizerConfig(iterations=8))
    opt.run()
    return [{k: v for k, v in r.items() if k != "seconds"} for r in opt.history]


@pytest.mark.parametrize("n", [1, 2])
def test_every_runtime_reports_the_requested_count(n):
    reported = set_threads(n)
    assert reported == {"torch": n, "numba": min(n, numba.config.NUMBA_NUM_THREADS), "blas": n}
    assert torch.get_num_threads() == n
    assert all(p["num_threads"] == n for p in threadpool_info() if p["user_api"] == "blas")


def test_each_thread_count_reproduces_its_run_exactly(sphere_cube):
    _, emb = sphere_cube
    one = history_without_times(emb, 1)
    two = history_without_times(emb, 2)
    assert history_without_times(emb, 1) == one
    assert history_without_times(emb, 2) == two


def test_bad_counts_are_refused():
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="positive integer"):
            set_threads(bad)


def test_cli_records_the_thread_count(tmp_path, capsys):
    V, F = shapes.icosphere(2)
    write_mesh(tmp_path / "s.obj", V, F)
    save_cage(tmp_path / "c.obj", *cube_cage(k=1, fit_to=V))
    args = ["optimize", "--mesh", str(tmp_path / "s.obj"), "--layout", str(tmp_path / "c.obj")]
    args += ["--iterations", "2", "--quiet", "--no-pictures", "--threads", "2"]
    assert main([*args, "--out", str(tmp_path / "run")]) == 0
    header = json.loads((tmp_path / "run" / "history.json").read_text())["header"]
    assert header["threads"] == 2 and torch.get_num_threads() == 2
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:
        main(["check", "--mesh", "m.obj", "--layout", "c.obj", "--threads", "0"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "--threads: must be >= 1, got 0" in err
