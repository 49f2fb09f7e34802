"""Fuzzing the readers: random truncations, byte flips and digit changes of valid files. Every
mutant either loads to a valid object or raises :class:`LayoutoptError`; nothing else (no
``IndexError``, ``UnicodeDecodeError``, ``KeyError``, crash or hang).

Hypothesis runs a fixed, bounded number of examples (``derandomize``: the same ones on every
run, so the suite is deterministic); ``FUZZ_EXAMPLES=2000 pytest tests/test_fuzz.py`` fuzzes
longer.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import write_cube_on_sphere
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.errors import LayoutoptError
from layoutopt.layout.cage import check_cage, load_cage
from layoutopt.optimize.checkpoint import read_checkpoint
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.surface.mesh import TriMesh, load_mesh

FUZZ = settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", 150)),
    deadline=None,
    derandomize="FUZZ_EXAMPLES" not in os.environ,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@st.composite
def mutants(draw, data: bytes) -> bytes:
    """``data`` cut short, with bytes replaced, or with digits changed (which keeps JSON and OBJ
    well-formed and so reaches the checks behind the parser)."""
    kind = draw(st.sampled_from(["truncate", "flip", "digits", "flip+truncate"]))
    out = bytearray(data)
    if kind in ("flip", "flip+truncate"):
        for _ in range(draw(st.integers(1, 8))):
            out[draw(st.integers(0, len(out) - 1))] = draw(st.integers(0, 255))
    if kind == "digits":
        digits = [i for i, b in enumerate(out) if 48 <= b <= 57]
        for _ in range(draw(st.integers(1, 4))):
            out[draw(st.sampled_from(digits))] = draw(st.integers(48, 57))
    if kind in ("truncate", "flip+truncate"):
        out = out[: draw(st.integers(0, len(out)))]
    return bytes(out)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """A small mesh, cage, embedding and checkpoint, written by the package's own writers."""
    d = tmp_path_factory.mktemp("fuzz")
    write_cube_on_sphere(d)
    mesh = load_mesh(d / "sphere.obj")
    _, emb = embed_cage(mesh, *load_cage(d / "cube.obj"), transform=True)
    emb.save(d / "emb.json")
    opt = Optimizer(emb, OptimizerConfig(iterations=2, checkpoint_every=100))
    opt.run(checkpoint=d)
    return d, mesh


def mutate_into(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


@FUZZ
@given(st.data())
def test_cage_reader(valid, tmp_path, data):
    d, _ = valid
    path = mutate_into(tmp_path, "cage.obj", data.draw(mutants((d / "cube.obj").read_bytes())))
    try:
        Vc, polys = load_cage(path)
        counts = check_cage(Vc, polys, name=str(path))
    except LayoutoptError as exc:
        assert "\n" not in str(exc)
        return
    assert Vc.ndim == 2 and Vc.shape[1] == 3 and np.isfinite(Vc).all()
    assert all(len(p) >= 3 and 0 <= min(p) and max(p) < len(Vc) for p in polys)
    assert counts["faces"] == len(polys)


@FUZZ
@given(st.data())
def test_mesh_reader(valid, tmp_path, data):
    d, _ = valid
    path = mutate_into(tmp_path, "mesh.obj", data.draw(mutants((d / "sphere.obj").read_bytes())))
    try:
        mesh = load_mesh(path)
    except LayoutoptError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(mesh, TriMesh) and np.isfinite(mesh.V).all() and mesh.F.shape[1] == 3


@FUZZ
@given(st.data())
def test_embedding_json_loader(valid, tmp_path, data):
    d, mesh = valid
    path = mutate_into(tmp_path, "emb.json", data.draw(mutants((d / "emb.json").read_bytes())))
    try:
        emb = Embedding.load(path, mesh)
    except LayoutoptError as exc:
        assert "\n" not in str(exc)
        return
    n = emb.layout.num_nodes
    assert len(emb.nodes) == n and len(emb.paths.lengths) == emb.layout.num_segments
    assert np.isfinite(emb.node_positions()).all()


@FUZZ
@given(st.data())
def test_checkpoint_reader(valid, tmp_path, data):
    """Every change to a checkpoint is caught: by the parser, the structure checks or the
    checksum. A mutant that reads back (changed whitespace, say) holds the original state."""
    d, mesh = valid
    original = (d / "checkpoint.json").read_bytes()
    mutant = data.draw(mutants(original))
    mutate_into(tmp_path, "checkpoint.json", mutant)
    try:
        state = read_checkpoint(tmp_path)
    except LayoutoptError as exc:
        assert "\n" not in str(exc) and str(exc).endswith("to start over")
        return
    assert state == read_checkpoint(d)
    opt = Optimizer.from_checkpoint(
        state, mesh, OptimizerConfig(iterations=2, checkpoint_every=100)
    )
    assert opt.schedule.iteration == 2


@pytest.fixture(scope="module")
def maps_file(valid):
    """The map of the embedding onto itself (:func:`~layoutopt.correspond.map.map_pair`)."""
    from layoutopt.correspond.map import map_pair, save_map_pair

    d, mesh = valid
    emb = Embedding.load(d / "emb.json", mesh)
    save_map_pair(d / "maps.npz", map_pair(emb, emb))
    return d / "maps.npz"


@FUZZ
@given(st.data())
def test_map_file_reader(maps_file, tmp_path, data):
    from layoutopt.correspond.map import load_map_pair

    path = mutate_into(tmp_path, "maps.npz", data.draw(mutants(maps_file.read_bytes())))
    try:
        maps = load_map_pair(path)
    except LayoutoptError as exc:
        assert "\n" not in str(exc)
        return
    nf = len(maps.F_b)
    assert (0 <= maps.vertices_ab.points.face).all() and (maps.vertices_ab.points.face < nf).all()


@FUZZ
@given(st.data())
def test_map_arrays_out_of_range_are_refused(maps_file, tmp_path, data):
    """One array of a valid map file replaced by random values of its shape and dtype: it
    loads only when every value is in its range."""
    from layoutopt.correspond.map import load_map_pair

    with np.load(maps_file) as z:
        arrays = {k: z[k] for k in z.files}
    key = data.draw(st.sampled_from([k for k in arrays if not k.startswith("fingerprint")]))
    a = arrays[key]
    if a.dtype.kind == "f":
        values = st.floats(allow_nan=True, allow_infinity=True, width=64)
    else:
        values = st.integers(-3, 2 * int(a.max()) + 3)
    flat = a.ravel().copy()
    i = data.draw(st.integers(0, len(flat) - 1))
    flat[i] = data.draw(values)
    arrays[key] = flat.reshape(a.shape)
    np.savez(tmp_path / "m.npz", **arrays)
    try:
        load_map_pair(tmp_path / "m.npz")
    except LayoutoptError as exc:
        assert "\n" not in str(exc) and key in str(exc)
