"""``layoutopt transfer``'s inputs (issue 24, class 6): a map file is validated on load (shapes,
ranges, finiteness, fingerprints, the folder's manifest) and a field must be a ``.npy`` array
of numbers with one entry per vertex or face; each failure is one line naming the problem."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from cli_helpers import cli, write_sphere_pair

from layoutopt.cli import main
from layoutopt.correspond.map import load_map_pair
from layoutopt.correspond.transfer import transfer_field

ERROR = "layoutopt: error: "
NV, NF = 162, 320  # icosphere(2)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A ``correspond`` folder (sphere to ellipsoid, the initial embeddings)."""
    d = tmp_path_factory.mktemp("transfer")
    write_sphere_pair(d)
    args = ["correspond", "--mesh-a", d / "sphere.obj", "--mesh-b", d / "ellipsoid.obj",
            "--layout", d / "cube.obj", "--out", d / "run", "--iterations", 0, "--no-picture"]  # fmt: skip
    assert main([str(a) for a in args]) == 0
    return d / "run"


def transfer(capsys, maps, field, out):
    return cli(capsys, "transfer", "--map", maps, "--field", field, "--out", out)


@pytest.fixture
def field(tmp_path):
    path = tmp_path / "f.npy"
    np.save(path, np.linspace(0.0, 1.0, NV))
    return path


def altered(run, tmp_path, **changes):
    """A standalone copy of the folder's maps.npz with some arrays replaced."""
    with np.load(run / "maps.npz") as z:
        arrays = {k: z[k] for k in z.files}
    for key, change in changes.items():
        arrays[key] = change(arrays[key])
    path = tmp_path / "maps.npz"
    np.savez(path, **arrays)
    return path


def test_a_valid_map_loads_and_carries_a_field(run, field, tmp_path, capsys):
    assert transfer(capsys, run, field, tmp_path / "g.npy") == (0, "")
    g = np.load(tmp_path / "g.npy")
    assert g.shape == (NV,) and np.isfinite(g).all() and 0 <= g.min() <= g.max() <= 1


def test_a_truncated_map_file_is_one_line(run, field, tmp_path, capsys):
    maps = tmp_path / "maps.npz"
    maps.write_bytes((run / "maps.npz").read_bytes()[:5000])
    assert transfer(capsys, maps, field, tmp_path / "g.npy") == (
        2,
        f"{ERROR}{maps}: not a readable map file (truncated or damaged: BadZipFile)\n",
    )


def test_a_map_file_replaced_in_its_folder_is_refused(run, field, tmp_path, capsys):
    folder = shutil.copytree(run, tmp_path / "run")
    altered(run, tmp_path, vertices_ab_X=lambda X: X + 1.0)
    shutil.copy(tmp_path / "maps.npz", folder / "maps.npz")
    assert transfer(capsys, folder, field, tmp_path / "g.npy") == (
        2,
        f"{ERROR}{folder / 'maps.npz'}: is not the file summary.json describes (an interrupted "
        "or another run's write); rerun the command that made it\n",
    )


def test_a_folder_without_its_summary_is_incomplete(run, field, tmp_path, capsys):
    folder = shutil.copytree(run, tmp_path / "run")
    (folder / "summary.json").unlink()
    assert transfer(capsys, folder, field, tmp_path / "g.npy") == (
        2,
        f"{ERROR}{folder}: no summary.json (not a complete correspond folder: rerun correspond)\n",
    )


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"centroids_ba_face": lambda f: f + NF}, "centroids_ba_face has face indices outside "
         f"0..{NF - 1} (the destination's)"),
        ({"centroids_ba_face": lambda f: f - f.max() - 1}, "centroids_ba_face has face indices "
         f"outside 0..{NF - 1} (the destination's)"),
        ({"vertices_ba_bary": lambda b: np.where(b > 0.5, np.nan, b)}, "vertices_ba_bary holds "
         "values that are not finite numbers"),
        ({"vertices_ba_bary": lambda b: b * 2}, "vertices_ba_bary has coordinates outside "
         "[0, 1] or not summing to 1"),
        ({"vertices_ba_face": lambda f: f[:-1]}, f"vertices_ba_face has shape ({NV - 1},), "
         f"expected ({NV},) (one entry per source vertex or face)"),
        ({"vertices_ab_st": lambda st: st + 2}, "vertices_ab_st has patch coordinates outside "
         "the unit square"),
        ({"vertices_ab_patch": lambda p: p - 10}, "vertices_ab_patch has a negative patch id"),
        ({"vertices_ab_face": lambda f: f.astype(float)}, "vertices_ab_face holds float64 "
         "values, not integers"),
        ({"F_a": lambda F: F[:, ::-1]}, "F_a does not match its fingerprint (a damaged file)"),
        ({"F_b": lambda F: F[:, :2]}, "F_b is not an (m, 3) integer face array"),
    ],
)  # fmt: skip
def test_a_map_array_that_fails_a_check_is_named(run, field, tmp_path, capsys, changes, message):
    maps = altered(run, tmp_path, **changes)
    assert transfer(capsys, maps, field, tmp_path / "g.npy") == (2, f"{ERROR}{maps}: {message}\n")


def test_a_map_without_an_array_is_named(run, tmp_path):
    with np.load(run / "maps.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "centroids_ab_st"}
    np.savez(tmp_path / "m.npz", **arrays)
    with pytest.raises(Exception, match=r"m\.npz: not a map file \(centroids_ab_st missing\)$"):
        load_map_pair(tmp_path / "m.npz")


@pytest.mark.parametrize(
    "value, message",
    [
        (np.array(["a"] * NV), "the field holds <U1 values; a field holds numbers (integers, "
         "floats, complex) or booleans"),
        (np.array(3.0), "the field is a single value (a 0-d array), not one value per vertex or "
         "face"),
        (np.zeros(NV - 1), f"the field has {NV - 1} entries; the source surface has {NV} "
         f"vertices and {NF} faces"),
    ],
)  # fmt: skip
def test_a_field_that_is_not_one_number_per_vertex_or_face_is_refused(
    run, tmp_path, capsys, value, message
):
    np.save(tmp_path / "f.npy", value)
    code, err = transfer(capsys, run, tmp_path / "f.npy", tmp_path / "g.npy")
    assert (code, err) == (2, f"{ERROR}{message}\n")
    assert not (tmp_path / "g.npy").exists()


def test_a_complex_field_keeps_both_parts(run, tmp_path, capsys):
    maps = load_map_pair(run / "maps.npz")
    re, im = np.linspace(0, 1, NV), np.linspace(2, 5, NV)
    np.save(tmp_path / "f.npy", re + 1j * im)
    assert transfer(capsys, run, tmp_path / "f.npy", tmp_path / "g.npy") == (0, "")
    g = np.load(tmp_path / "g.npy")
    # interpolation is linear: the parts carried together equal the parts carried one by one
    assert g.dtype == np.complex128
    np.testing.assert_allclose(g.real, transfer_field(maps, re), atol=1e-15)
    np.testing.assert_allclose(g.imag, transfer_field(maps, im), atol=1e-15)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"1.0\n2.0\n3.0\n", "a text file, not a .npy array (save the field with numpy.save)"),
        (b"\xff\xfe\x00binary", "not a .npy file, not a .npy array (save the field with "
         "numpy.save)"),
    ],
)  # fmt: skip
def test_a_field_file_that_is_not_npy_says_what_it_is(run, tmp_path, capsys, content, message):
    (tmp_path / "f.npy").write_bytes(content)
    code, err = transfer(capsys, run, tmp_path / "f.npy", tmp_path / "g.npy")
    assert (code, err) == (2, f"{ERROR}{tmp_path / 'f.npy'}: {message}\n")


def test_an_npz_or_pickled_field_says_what_it_is(run, tmp_path, capsys):
    np.savez(tmp_path / "f.npz", a=np.zeros(NV))
    code, err = transfer(capsys, run, tmp_path / "f.npz", tmp_path / "g.npy")
    assert (code, err) == (
        2,
        f"{ERROR}{tmp_path / 'f.npz'}: a .npz archive, not a .npy array (save one field with "
        "numpy.save)\n",
    )
    np.save(tmp_path / "o.npy", np.array([{"a": 1}] * NV, dtype=object), allow_pickle=True)
    code, err = transfer(capsys, run, tmp_path / "o.npy", tmp_path / "g.npy")
    assert (code, err) == (
        2,
        f"{ERROR}{tmp_path / 'o.npy'}: the .npy file holds Python objects, not numbers\n",
    )
