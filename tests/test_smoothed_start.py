"""The optimizer's start on a smoothed copy of the surface (issue 23, heavy noise): Taubin
smoothing keeps the faces, a start the optimizer can work from is returned as it is, one it
cannot work from is begun on the smoothed copy and carried back valid and lower."""

import re

import numpy as np

import layoutopt.optimize.run as run_module
from layoutopt import TriMesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy import objective as objective_module
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.optimize import multires
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.run import STATUS
from layoutopt.optimize.start import PROBE_ITERATIONS, optimizer_start
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.initial import initial_embedding
from layoutopt.surface import shapes
from layoutopt.surface.directions import rosy4_field
from layoutopt.surface.smooth import taubin_smoothed


def noisy_sphere_start(amplitude: float, seed: int):
    """A cube layout's start (projection or repair) on a noisy sphere, and its projection."""
    V, F = shapes.icosphere(3)
    mesh = TriMesh(*shapes.noisy(V, F, amplitude, seed=seed), name="noisy sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    return initial_embedding(mesh, emb).valid_embedding(), emb


def test_taubin_smoothing_keeps_faces_and_frame_and_removes_noise():
    V, F = shapes.icosphere(3)
    mesh = TriMesh(*shapes.noisy(V, F, 2.0, seed=1), name="noisy sphere")
    smooth = taubin_smoothed(mesh, 10)
    assert np.array_equal(smooth.F, mesh.F) and smooth.transform is mesh.transform
    radius = np.linalg.norm(mesh.V, axis=1)
    radius_smooth = np.linalg.norm(smooth.V, axis=1)
    assert radius_smooth.std() < 0.5 * radius.std()
    assert abs(radius_smooth.mean() - 1) < 0.02  # Taubin does not shrink the sphere
    assert np.array_equal(taubin_smoothed(mesh, 0).V, mesh.V)


def test_taubin_smoothing_keeps_the_boundary():
    mesh = TriMesh(*shapes.noisy(*shapes.hemisphere(8), 1.0, seed=0), name="noisy hemisphere")
    smooth = taubin_smoothed(mesh, 5)
    b = mesh.is_boundary_vertex
    assert np.array_equal(smooth.V[b], mesh.V[b]) and not np.allclose(smooth.V[~b], mesh.V[~b])


def test_a_start_without_flipped_faces_is_returned_as_it_is():
    V, F = shapes.icosphere(3)
    mesh = TriMesh(V, F, name="sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    begun = optimizer_start(emb, OptimizerConfig(), emb)
    assert begun.embedding is emb and not begun.folded and not begun.smoothed
    assert begun.note == "" and begun.energy == begun.energy_given < np.inf


def test_a_start_with_flipped_faces_that_optimizes_is_returned_with_its_probe_as_the_run():
    start, emb = noisy_sphere_start(3.0, 0)
    cfg = OptimizerConfig(iterations=30)
    begun = optimizer_start(start, cfg, emb)
    assert begun.embedding is start and not begun.folded and begun.note == ""
    probe = begun.optimizer
    assert probe is not None and len(probe.history) == PROBE_ITERATIONS
    assert begun.evaluation.energy == Optimizer(start, cfg).last.evaluation.energy
    probe.run()
    fresh = Optimizer(start, cfg)
    fresh.run()
    # the probe's iterations are the run's first ones: the same run, to the bit
    assert [r["energy"] for r in probe.history] == [r["energy"] for r in fresh.history]
    assert np.array_equal(probe.result.embedding.nodes.bary, fresh.result.embedding.nodes.bary)


def test_the_start_the_probe_and_the_run_solve_the_field_once(monkeypatch):
    # a second solve of the same field costs 10 s and 0.4 GB at 300,000 faces (issue 25)
    solves = []

    def counting(mesh, **kwargs):
        solves.append(mesh.num_faces)
        return rosy4_field(mesh, **kwargs)

    monkeypatch.setattr(objective_module, "rosy4_field", counting)
    start, emb = noisy_sphere_start(3.0, 0)
    cfg = OptimizerConfig(iterations=25)
    begun = optimizer_start(start, cfg, emb)
    assert begun.optimizer is not None and begun.begin(cfg) is begun.optimizer
    assert begun.optimizer.objective is begun.objective
    assert solves == [start.mesh.num_faces]


def test_a_start_without_a_probe_begins_on_its_objective_as_a_fresh_run():
    V, F = shapes.icosphere(3)
    mesh = TriMesh(V, F, name="sphere").normalized()
    _, emb = embed_cage(mesh, *cube_cage(k=1, fit_to=mesh.V), transform=False)
    cfg = OptimizerConfig(iterations=8)
    begun = optimizer_start(emb, cfg, emb)
    assert begun.optimizer is None
    opt = begun.begin(cfg, level=2)
    assert opt.objective is begun.objective and opt.level == 2
    opt.run()
    fresh = Optimizer(emb, cfg, level=2)
    fresh.run()
    assert [r["energy"] for r in opt.history] == [r["energy"] for r in fresh.history]


def test_the_probe_stops_at_the_runs_own_cap():
    start, emb = noisy_sphere_start(3.0, 0)
    begun = optimizer_start(start, OptimizerConfig(iterations=5), emb)
    assert begun.optimizer is not None and len(begun.optimizer.history) == 5


def test_a_coarse_to_fine_run_checks_its_start_on_the_coarsest_level(monkeypatch):
    V, F = shapes.icosphere(4)
    mesh = TriMesh(V, F, name="sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    _, start = embed_cage(mesh, Vc, polys, transform=False)
    seen = []

    def recording(embedding, config, layout=None, **kwargs):
        seen.append(embedding.mesh.num_faces)
        return optimizer_start(embedding, config, layout, **kwargs)

    monkeypatch.setattr(multires, "optimizer_start", recording)
    cfg = OptimizerConfig(iterations=10, levels=(600, 1500), refine_iterations=5)
    opt = multires.coarse_to_fine(start, cfg)
    assert len(seen) == 1 and seen[0] < 0.2 * start.mesh.num_faces
    assert [r["level"] for r in opt.history][:1] == [0]


def test_a_failing_start_begins_on_a_smoothed_copy():
    # Its probe falls from 3.5e4 to 937 and stalls. (At 2.0, seed 1, the probe used to stall
    # too; since the optimizer holds the patch of a one-face energy jump instead of halving
    # every step, that start optimizes as it is: 102 -> 44.5.)
    start, emb = noisy_sphere_start(2.5, 1)
    begun = optimizer_start(start, OptimizerConfig(), emb)
    assert begun.folded and begun.smoothed and "started on a smoothed copy" in begun.note
    moved = begun.embedding
    assert moved.mesh is start.mesh
    assert moved.layout.is_corner.sum() == start.layout.is_corner.sum()
    assert build_overlay(moved).is_valid
    assert begun.energy < 0.5 * begun.energy_given
    opt = Optimizer(moved, OptimizerConfig(iterations=40))
    assert opt.last.evaluation.energy == begun.energy
    opt.run()
    assert opt.result.evaluation.energy < 0.8 * begun.energy
    assert build_overlay(opt.result.embedding).is_valid


def test_optimize_says_when_it_begins_on_a_smoothed_copy(tmp_path, capsys):
    V, F = shapes.noisy(*shapes.icosphere(3), 2.0, seed=1)  # the failing start above, from files
    write_mesh(tmp_path / "noisy.obj", V, F)
    save_cage(tmp_path / "cube.obj", *cube_cage(k=1, fit_to=V))
    out = tmp_path / "run"
    files = ["--mesh", str(tmp_path / "noisy.obj"), "--layout", str(tmp_path / "cube.obj")]
    assert main(["optimize", *files, "--out", str(out), "--iterations", "20", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("started on a smoothed copy of the surface") == 1
    assert not re.search(r"^layoutopt: (start|optimize):", err, re.M)  # --quiet: no progress
    assert (out / "optimized.json").exists()


def test_optimize_reports_the_phases_of_its_start(tmp_path, capsys, monkeypatch):
    """The failing start above, from files, with progress in a log (issue 25): a line per phase
    on stderr, in order, and status.json naming each phase as it happens."""
    V, F = shapes.noisy(*shapes.icosphere(3), 2.0, seed=1)
    write_mesh(tmp_path / "noisy.obj", V, F)
    save_cage(tmp_path / "cube.obj", *cube_cage(k=1, fit_to=V))
    phases = []
    real = run_module.atomic_write_json

    def record(path, data, *args):
        if path.name == STATUS and (not phases or phases[-1] != (data["state"], data["phase"])):
            phases.append((data["state"], data["phase"]))
        real(path, data, *args)

    monkeypatch.setattr(run_module, "atomic_write_json", record)
    out = tmp_path / "run"
    files = ["--mesh", str(tmp_path / "noisy.obj"), "--layout", str(tmp_path / "cube.obj")]
    assert main(["optimize", *files, "--out", str(out), "--iterations", "20"]) == 0
    assert phases == [
        ("running", name)
        for name in ("field", "start check", "probe", "smoothed start", "start files")
        + ("iterations", "results")
    ] + [("complete", "done")]
    lines = capsys.readouterr().err.splitlines()
    patterns = [
        r"layoutopt: start: alignment field solved \([0-9.]+ s\)",
        r"layoutopt: start: checked \(energy [0-9.e+]+, (\d+) flipped faces; [0-9.]+ s\)",
        r"layoutopt: start: probing 20 iterations \(the map folds: (\d+) flipped faces\)",
        r"layoutopt: start: probe failed \(energy .*, .* after 20 iterations; [0-9.]+ s\)",
        r"layoutopt: start: making a start on a smoothed copy \((\d+) flipped faces; .*\)",
        r"layoutopt: the start fails \(.*\); started on a smoothed copy of the surface .*",
        r"layoutopt: start: before.png drawn \([0-9.]+ s\)",
        r"layoutopt: optimize: optimizing, up to 20 iterations \(from 0\)",
        r"layoutopt: optimize: done at iteration 20, energy [0-9.]+ \([0-9.]+ s\)",
    ]
    assert len(lines) == len(patterns), lines
    found = [re.fullmatch(pattern, line) for line, pattern in zip(lines, patterns)]
    assert all(found), list(zip(lines, patterns))
    flipped = {found[k][1] for k in (1, 2, 4)}
    assert len(flipped) == 1 and int(flipped.pop()) > 0  # one count, the start's
