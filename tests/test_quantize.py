"""The quantized second stage: fixed grid domains in the energy, and the re-optimization."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from layoutopt.cli import main
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.energy.grid_maps import GridDomains, patch_turns, tjunction_knots
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import LayoutError
from layoutopt.files import MANIFEST_FILES, file_sha256
from layoutopt.io import write_mesh
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.extract import extract_quads, sidecar_path
from layoutopt.quads.quality import quad_quality
from layoutopt.quads.quantize import grid_domains, quantized_path, quantized_stage
from layoutopt.quads.sizes import (
    chord_sizes,
    embedded_arc_lengths,
    patch_side_lengths,
    side_arc_counts,
    sizes_from_side_counts,
)
from layoutopt.surface.mesh import load_mesh
from layoutopt.surface.shapes import rounded_cube


def system_of(emb):
    ov = build_overlay(emb)
    return ov, PatchSystem.of_overlay(ov, emb.layout.num_patches)


def neighbours(layout) -> list:
    """Per patch, per side from its first corner, the patches across that side's arcs: what
    stays when resampling renumbers nodes and arcs."""
    across: dict[int, list[int]] = {}
    for p, sides in enumerate(layout.patch_sides):
        for side in sides:
            for a, _ in side:
                across.setdefault(a, []).append(p)
    return [
        [[q for a, _ in side for q in across[a] if q != p] for side in sides]
        for p, sides in enumerate(layout.patch_sides)
    ]


@pytest.fixture(scope="module")
def merged_cube(sphere_mesh):
    """The 24-patch cube layout of the sphere with two quads of one cube face merged into a
    2 x 1 patch: the two ends of the arc they shared are its T-junctions, each in the middle of
    a long side, between arcs of two chords."""
    Vc, polys = cube_cage(k=2, fit_to=sphere_mesh.V)
    valence = np.bincount(np.concatenate(polys))
    # Quads i = [u, v, a1, a2] and j = [v, u, b1, b2] share the arc u - v between valence-4 nodes.
    i, u, v = next(
        (i, p[k], p[(k + 1) % 4])
        for i, p in enumerate(polys)
        for k in range(4)
        if valence[p[k]] == valence[p[(k + 1) % 4]] == 4
    )
    j = next(j for j, q in enumerate(polys) if j != i and u in q and v in q)
    a, b = polys[i], polys[j]
    a, b = a[a.index(u) :] + a[: a.index(u)], b[b.index(v) :] + b[: b.index(v)]
    merged = [q for k, q in enumerate(polys) if k not in (i, j)] + [[v, *a[2:], u, *b[2:]]]
    bar = len(merged) - 1
    return embed_cage(sphere_mesh, Vc, merged, transform=False, tjunctions={u: bar, v: bar})


def tjunction_offsets(emb, sizes) -> np.ndarray:
    """Per T-junction, the distance in cells between its place on its bar side by arc length
    and its grid index (the quads of the arcs before it)."""
    L = embedded_arc_lengths(emb)
    out = []
    for side in (s for sides in emb.layout.patch_sides for s in sides if len(s) > 1):
        arcs = [a for a, _ in side]
        k = sizes.arc_size[arcs]
        at = np.cumsum(L[arcs])[:-1] / L[arcs].sum() * k.sum()
        out += list(np.abs(at - np.cumsum(k)[:-1]))
    return np.array(out)


def test_quantized_stage_moves_tjunctions_to_their_grid_index(merged_cube):
    # Chord integers 2 and 4 on the two arcs of each long side put its T-junction at a third
    # of the side, one cell from where it sits (the middle). The stage parametrizes those sides
    # arc by arc, so the energy pulls the T-junctions there; the control holds them mid-side
    # in the same fixed rectangles and leaves them far off.
    lay, emb = merged_cube
    chord, C = arc_chords(lay)
    bar = lay.tjunctions[next(iter(lay.tjunctions))]
    k = np.full(C, 3)
    long_sides = [s for s in lay.patch_sides[bar] if len(s) == 2]
    k[chord[long_sides[0][0][0]]], k[chord[long_sides[0][1][0]]] = 2, 4
    sizes = chord_sizes(lay, k)
    before = tjunction_offsets(emb, sizes)
    assert len(before) == 2 and (before > 0.9).all()
    cfg = OptimizerConfig(weights=ObjectiveWeights(w_align=0.0), iterations=30)
    stage = quantized_stage(emb, sizes, iterations=30, config=cfg)
    assert side_arc_counts(stage.sizes) == side_arc_counts(sizes)
    after = tjunction_offsets(stage.embedding, stage.sizes)
    domains = grid_domains(emb, sizes)
    mid = replace(domains, side_counts=[[[1] * len(s) for s in p] for p in domains.side_counts])
    opt = Optimizer(emb, cfg, objective=Objective(emb.mesh, cfg.weights, domains=mid))
    opt.run()
    held = opt.result.embedding
    control = tjunction_offsets(held, sizes_from_side_counts(held.layout, side_arc_counts(sizes)))
    assert after.max() < 0.4 and control.min() > 0.6
    assert extract_quads(stage.embedding, stage.sizes).num_quads == sizes.num_quads


def test_arc_by_arc_sides_are_differentiable(merged_cube):
    # The T-junction knots of the energy's boundary map against central differences.
    lay, emb = merged_cube
    ov, system = system_of(emb)
    sizes = chord_sizes(lay, np.arange(2, 2 + arc_chords(lay)[1]))
    knots = tjunction_knots(lay, system, ov, side_arc_counts(sizes), patch_turns(lay, system, ov))
    assert len(knots) == 2
    rng = np.random.default_rng(0)
    X0 = ov.V.copy()
    dX = rng.normal(size=X0.shape)
    W = torch.from_numpy(rng.normal(size=(len(system.copy_vertex), 2)))

    def f(X):
        return (system.harmonic_map(X, side_knots=knots).uv * W).sum()

    X = torch.from_numpy(X0).requires_grad_(True)
    f(X).backward()
    # The overlay's slivers make the map strongly curved: the difference converges below 1e-7.
    h = 1e-8
    fd = (f(torch.from_numpy(X0 + h * dX)) - f(torch.from_numpy(X0 - h * dX))).item() / (2 * h)
    assert (X.grad.numpy() * dX).sum() == pytest.approx(fd, rel=1e-5)


def test_side_counts_of_another_layout_are_refused(merged_cube):
    lay, emb = merged_cube
    counts = side_arc_counts(chord_sizes(lay, np.full(arc_chords(lay)[1], 2)))
    counts[-1][1][0] = 3
    with pytest.raises(LayoutError, match="grid size differs along chord .*not the same layout"):
        sizes_from_side_counts(lay, counts)
    with pytest.raises(LayoutError, match="other numbers of arcs: not the same layout"):
        sizes_from_side_counts(lay, [*counts[:-1], [[4], [4], [4], [4]]])
    with pytest.raises(LayoutError, match="side counts must be integers per arc"):
        sizes_from_side_counts(lay, [*counts[:-1], 4])


def test_fixed_domains_are_the_grids_in_the_systems_corner_order(sphere_cube):
    _, emb = sphere_cube
    ov, system = system_of(emb)
    nm = np.array([[2, 5]] * emb.layout.num_patches)
    dims, blend = GridDomains(nm, np.full(len(nm), 0.1)).dims(emb.layout, system, ov)
    turn = patch_turns(emb.layout, system, ov)
    # A patch whose system side 0 is its layout side 1 or 3 is 5 cells wide in the system.
    expected = np.where((turn % 2 == 0)[:, None], [0.2, 0.5], [0.5, 0.2])
    np.testing.assert_allclose(dims.numpy(), expected)
    assert blend == 1.0
    X = torch.from_numpy(ov.V)
    hm = system.harmonic_map(X, fixed=(dims, 1.0))
    np.testing.assert_allclose(hm.W.numpy(), expected[:, 0])
    np.testing.assert_allclose(hm.H.numpy(), expected[:, 1])
    # Blend 0 is the free rectangle of Section 5.1 (averaged opposite sides).
    free = system.harmonic_map(X)
    half = system.harmonic_map(X, fixed=(dims, 0.5))
    np.testing.assert_allclose(half.W.numpy(), 0.5 * (free.W.numpy() + expected[:, 0]))
    np.testing.assert_allclose(system.harmonic_map(X, fixed=(dims, 0.0)).uv, free.uv)


def test_cells_keep_each_patchs_area_or_share_one_size(sphere_cube):
    _, emb = sphere_cube
    sizes = chord_sizes(emb.layout, [2, 3, 6])
    WH = patch_side_lengths(emb.layout, embedded_arc_lengths(emb))
    nm = sizes.patch_size
    d = grid_domains(emb, sizes, "patch")
    np.testing.assert_allclose((nm * d.cell[:, None]).prod(axis=1), WH.prod(axis=1))
    c = grid_domains(emb, sizes, "common").cell
    assert np.ptp(c) == 0
    assert (nm.prod(axis=1) * c**2).sum() == pytest.approx(WH.prod(axis=1).sum())
    with pytest.raises(LayoutError, match="cell must be one of patch, common"):
        grid_domains(emb, sizes, "square")


def test_quantized_stage_lowers_the_aspect_and_keeps_the_layout(sphere_cube):
    # Chord integers 2, 2, 6 on the cube layout of a sphere: the patches crossed by the third
    # chord are nearly square but get 2 x 6 grids, quads of aspect about 3. Fixed to 2 x 6
    # square cells, the energy pulls those patches long and the others short.
    _, emb = sphere_cube
    sizes = chord_sizes(emb.layout, [2, 2, 6])
    before = quad_quality(*(lambda q: (q.V, q.Q))(extract_quads(emb, sizes)))
    cfg = OptimizerConfig(weights=ObjectiveWeights(w_align=0.0))
    stage = quantized_stage(emb, sizes, iterations=40, blend=1.0, config=cfg)
    after_q = extract_quads(stage.embedding, stage.sizes)
    after = quad_quality(after_q.V, after_q.Q)
    assert after.aspect_ratio.mean() < before.aspect_ratio.mean() - 0.1
    assert stage.energy_after < stage.energy_before
    # the layout is the same: patches, their corners and their grids
    lay0, lay1 = emb.layout, stage.embedding.layout
    assert lay1.num_patches == lay0.num_patches
    assert np.count_nonzero(lay1.is_corner) == np.count_nonzero(lay0.is_corner)
    assert neighbours(lay1) == neighbours(lay0)
    np.testing.assert_array_equal(stage.sizes.patch_size, sizes.patch_size)
    assert after_q.num_quads == sizes.num_quads
    assert stage.report()["stage"] == "quantized"


def test_quantized_stage_refuses_other_layouts_sizes(sphere_cube, torus_grid):
    layout, _ = torus_grid
    sizes = chord_sizes(layout, np.ones(arc_chords(layout)[1], int))
    with pytest.raises(LayoutError, match="another layout"):
        quantized_stage(sphere_cube[1], sizes, iterations=1)


def test_objective_with_fixed_domains_differs_only_through_them(sphere_cube):
    _, emb = sphere_cube
    ov, system = system_of(emb)
    WH = patch_side_lengths(emb.layout, embedded_arc_lengths(emb))
    # Cells that reproduce the free rectangles exactly: a 1 x 1 grid of cell W x H is not square,
    # so take the free W, H through blend 0: the same energy as the free objective.
    w = ObjectiveWeights(w_align=0.0)
    free = Objective(emb.mesh, w).evaluate(emb)
    nm = np.ones((emb.layout.num_patches, 2), np.int64)
    zero = Objective(emb.mesh, w, domains=GridDomains(nm, WH[:, 0], 0.0)).evaluate(emb)
    assert zero.energy == pytest.approx(free.energy, rel=1e-12)
    fixed = Objective(emb.mesh, w, domains=GridDomains(nm, WH[:, 0], 1.0)).evaluate(emb)
    assert fixed.energy != pytest.approx(free.energy, rel=1e-6)


def test_cli_quantize_writes_the_embedding_and_records_the_stage(tmp_path, capsys):
    V, F = rounded_cube(10)
    write_mesh(tmp_path / "m.obj", V, F)
    mesh = load_mesh(tmp_path / "m.obj")
    _, emb = embed_cage(mesh, *cube_cage(1, fit_to=V), transform=True)
    emb.save(tmp_path / "e.json")
    out = tmp_path / "q.obj"
    args = ["quads", "--mesh", str(tmp_path / "m.obj"), "--embedding", str(tmp_path / "e.json")]
    args += ["--out", str(out), "--quads", "216", "--quantize", "--quantize-iterations", "3"]
    assert main([*args, "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "quantized stage: 3 iterations, energy" in text and "216 quads" in text
    side = json.loads(sidecar_path(out).read_text())
    stage = side["quantized_stage"]
    assert stage["stage"] == "quantized" and stage["iterations"] == 3
    assert stage["energy_after"] <= stage["energy_before"]
    assert side["chords"]["num_quads"] == 216
    again = Embedding.load(quantized_path(out), mesh)
    assert again.layout.num_patches == 6
    # the embedding is part of the quads' commit: hashed in the sidecar, gone with a plain rerun
    assert side[MANIFEST_FILES] == {
        name: file_sha256(tmp_path / name) for name in ("q.obj", "q.quantized.json")
    }
    assert main([*args[:-3], "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("q.", ".q"))) == [
        "q.obj",
        "q.quads.json",
    ]


def test_an_interrupted_quantize_leaves_no_embedding(tmp_path, capsys, monkeypatch):
    # A Ctrl-C while the quads are written, after the re-optimized embedding was: neither stays.
    import layoutopt.quads.extract as extract

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    V, F = rounded_cube(6)
    write_mesh(tmp_path / "m.obj", V, F)
    mesh = load_mesh(tmp_path / "m.obj")
    _, emb = embed_cage(mesh, *cube_cage(1, fit_to=V), transform=True)
    emb.save(tmp_path / "e.json")
    args = ["quads", "--mesh", str(tmp_path / "m.obj"), "--embedding", str(tmp_path / "e.json")]
    args += ["--out", str(tmp_path / "q.obj"), "--quads", "54", "--quantize"]
    monkeypatch.setattr(extract, "write_polygon_mesh", interrupted)
    assert main([*args, "--quantize-iterations", "1", "--quiet"]) == 130
    assert capsys.readouterr().err == "layoutopt: interrupted\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.json", "m.obj"]
