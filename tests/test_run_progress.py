"""What a run reports while it goes (issue 25): a line per stage and per level of a coarse-to-fine
run when stderr is not a terminal, a tqdm bar per level on one, and a ``status.json`` that
follows the level, the iteration and the last checkpoint."""

from __future__ import annotations

import io
import re

import pytest

import layoutopt.optimize.run as run_module
from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage, perturb_cage
from layoutopt.optimize.multires import coarse_to_fine
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.optimize.progress import Progress
from layoutopt.optimize.run import STATUS, optimize_run
from layoutopt.surface import shapes

CONFIG = OptimizerConfig(iterations=20, levels=(300,), refine_iterations=20)


@pytest.fixture(scope="module")
def start():
    mesh = TriMesh(*shapes.icosphere(3), name="sphere").normalized()
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, perturb_cage(Vc, polys, 0.3, seed=1), polys, transform=False)
    return emb


def test_every_stage_and_level_is_a_line_in_a_log(start):
    log = io.StringIO()
    opt = coarse_to_fine(start, CONFIG, progress=Progress(stream=log))
    with Progress(stream=log).iterations("level 1", 20) as tick:
        opt.run(callback=tick)
    lines = log.getvalue().splitlines()
    patterns = [
        r"layoutopt: level 0: remeshing to about 300 faces",
        r"layoutopt: level 0: \d+ faces; moving the embedding there",
        r"layoutopt: level 0: optimizing, up to 20 iterations \(from 0\)",
        r"layoutopt: level 0: done at iteration (\d+), energy [0-9.]+ \([0-9.]+ s\)",
        r"layoutopt: level 1: moving the embedding to the input mesh \(1280 faces\)",
        r"layoutopt: level 1: optimizing, up to 20 iterations \(from 0\)",
        r"layoutopt: level 1: done at iteration 20, energy [0-9.]+ \([0-9.]+ s\)",
    ]
    assert len(lines) == len(patterns), lines
    for line, pattern in zip(lines, patterns):
        assert re.fullmatch(pattern, line), line
    coarse = int(re.fullmatch(patterns[3], lines[3])[1])
    assert coarse == sum(r["level"] == 0 for r in opt.history)


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_a_bar_per_level(start):
    screen = Terminal()
    coarse_to_fine(start, CONFIG, progress=Progress(stream=screen))
    text = screen.getvalue()
    assert "\r" in text and re.search(r"level 0: +\d+%\|", text), text[-300:]
    assert "layoutopt: level 0: remeshing to about 300 faces\n" in text


def test_a_silent_progress_prints_nothing(start, capsys):
    coarse_to_fine(start, CONFIG)
    assert capsys.readouterr().err == ""


def test_status_follows_level_iteration_and_checkpoint(tmp_path, monkeypatch):
    V, F = shapes.icosphere(3, radius=2.0)
    write_mesh(tmp_path / "sphere.obj", V, F)
    Vc, polys = cube_cage(k=1, samples_per_arc=1, fit_to=V)
    save_cage(tmp_path / "cube.obj", perturb_cage(Vc, polys, 0.3, seed=1), polys)
    seen, phases = [], []
    real = run_module.atomic_write_json

    def record(path, data, *args):
        if path.name == STATUS:
            seen.append((data["state"], data["level"], data["iteration"], data["checkpoint"]))
            assert data["levels"] == 2
            if not phases or phases[-1] != (data["level"], data["phase"]):
                phases.append((data["level"], data["phase"]))
        real(path, data, *args)

    monkeypatch.setattr(run_module, "atomic_write_json", record)
    out = tmp_path / "run"
    opt = optimize_run(
        tmp_path / "sphere.obj", tmp_path / "cube.obj", out, CONFIG, progress=False, pictures=False
    )
    coarse = sum(r["level"] == 0 for r in opt.history)
    assert coarse >= 10  # the coarse level's patience is 10 iterations
    assert seen[0] == ("running", 0, 0, None)
    assert ("running", 0, 10, None) in seen  # the coarse level, not checkpointed
    assert ("running", 1, 10, 10) in seen and ("running", 1, 20, 20) in seen
    assert seen[-1] == ("complete", 1, 20, 20)
    order = [(level, it) for _, level, it, _ in seen]
    assert order == sorted(order)  # never backwards
    # the start is checked on the coarsest level, where it runs (no flipped faces: no probe)
    assert phases == [
        (0, "field"),
        (0, "start files"),
        (0, "transfer"),
        (0, "start check"),
        (0, "iterations"),
        (0, "transfer"),  # to the input mesh
        (1, "iterations"),
        (1, "results"),
        (1, "done"),
    ]
