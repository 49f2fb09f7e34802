"""A small version of issue 23's generated family of non-isometric pairs
(:mod:`evaluation.deformed_pairs`): low-resolution shapes, few patches and iterations; every pair
starts, gives valid embeddings and a finite map, and the map's error against the known
correspondence stays under thresholds measured with a margin (the full family's target is p95
<= 0.05 at 150 patches, ``docs/evaluation.md``)."""

import numpy as np
import pytest

from evaluation.correspondence import make_layout
from evaluation.deformed_pairs import asymmetric, blob, deformed, run_pair, unit_frame, warp_pair
from layoutopt.io import write_mesh
from layoutopt.optimize.optimizer import OptimizerConfig
from layoutopt.surface import shapes
from layoutopt.surface.mesh import load_mesh

SMALL = {"blob": lambda: asymmetric(*blob(3)), "cube": lambda: asymmetric(*shapes.rounded_cube(8))}


@pytest.fixture(scope="module")
def layouts(tmp_path_factory):
    out = tmp_path_factory.mktemp("family")
    made = {}
    for name, make in SMALL.items():
        V, F = make()
        V = unit_frame(V)
        write_mesh(out / f"{name}.obj", V, F)
        mesh = load_mesh(out / f"{name}.obj")
        made[name] = (V, F, mesh, make_layout(mesh, "auto", 40, seed=0)[1], out)
    return made


@pytest.mark.slow
@pytest.mark.parametrize("shape", list(SMALL))
@pytest.mark.parametrize("deformation", ["stretch", "bend"])
def test_small_family_pair_starts_and_maps_near_the_truth(layouts, shape, deformation):
    V, F, mesh_a, emb_a, out = layouts[shape]
    Vb, Fb, truth = deformed(deformation, V, F)
    path_b = out / f"{shape}_{deformation}.obj"
    write_mesh(path_b, Vb, Fb)
    row = run_pair(mesh_a, emb_a, path_b, truth, OptimizerConfig(iterations=20))
    assert row["started"], row.get("error")
    assert row["optimized"] and row["valid"]
    assert row["error"]["p95"] <= P95[shape, deformation], row["error"]
    assert np.isfinite(row["error"]["max"])


#: p95 of the map error, about 1.45x what these settings measured (blob 0.027 / 0.048, cube
#: 0.022 / 0.034 for stretch / bend; 40 patches, 20 iterations, one thread).
P95 = {
    ("blob", "stretch"): 0.04,
    ("blob", "bend"): 0.07,
    ("cube", "stretch"): 0.035,
    ("cube", "bend"): 0.05,
}


def test_warp_pair_measures_in_b_normalized_frame(tmp_path):
    """The warp of A onto itself is the identity (``tests/test_warp.py``), so against the true
    images the error is zero, and against images moved by ``d`` in the file's coordinates it
    is ``|d|`` in B's normalized frame, over the square root of B's area, at every vertex."""
    V, F = asymmetric(*blob(2))
    V = unit_frame(V)
    write_mesh(tmp_path / "a.obj", V, F)
    a = load_mesh(tmp_path / "a.obj")
    assert warp_pair(a, a, V)["error"]["max"] < 1e-6
    d = np.array([0.0, 0.03, 0.04])
    row = warp_pair(a, a, V + d)
    expected = a.transform.scale * 0.05 / np.sqrt(a.total_area)
    assert row["error"]["mean"] == pytest.approx(expected, rel=1e-6)
    assert row["error"]["max"] == pytest.approx(expected, rel=1e-6)
