"""A small version of issue 23's generated family of non-isometric pairs
(:mod:`evaluation.deformed_pairs`): low-resolution shapes, few patches and iterations; every pair
starts, gives valid embeddings and a finite map, and the map's error against the known
correspondence stays under thresholds measured with a margin (the full family's target is p95
<= 0.05 at 150 patches, ``docs/evaluation.md``)."""

import numpy as np
import pytest

from evaluation.correspondence import make_layout
from evaluation.deformed_pairs import asymmetric, blob, deformed, run_pair, unit_frame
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
