"""Sharp features are on by default (issue 22), with one set of knobs on every command.

On a surface without a crease after the fold filter (an icosphere; the remeshed bundled bunny,
slow) ``layout``, ``optimize`` and ``quads`` write the same bytes with features on (the default)
and off (``--no-features``); on the box they are on without a flag (the optimize run snaps onto
its edges, QuadriFlow's peer runs preserve-sharp); a run at another ``--feature-angle`` does not
resume as a default one; the old opt-in flags are accepted, each with a one-line notice.
"""

from __future__ import annotations

import json

import pytest
from quad_cases import cube_quads

from layoutopt.cli import build_parser, main
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init import cube_cage
from layoutopt.quads.quality import quad_triangles
from layoutopt.surface import shapes
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh, load_mesh

#: Files of an optimize folder whose bytes hold timings (the per-iteration seconds, and the
#: checkpoint's checksum of them), compared without them.
TIMED = {"history.json", "status.json", "checkpoint.json"}


def without_times(data):
    """``data`` (parsed JSON) without its ``seconds`` and ``checksum`` entries."""
    if isinstance(data, dict):
        return {k: without_times(v) for k, v in data.items() if k not in ("seconds", "checksum")}
    if isinstance(data, list):
        return [without_times(x) for x in data]
    return data


def run(capsys, *argv) -> str:
    """``layoutopt *argv``'s standard output (it must succeed)."""
    assert main([str(a) for a in argv]) == 0
    return capsys.readouterr().out


def on_and_off(tmp_path, capsys, mesh_path, patches: int) -> None:
    """``layout``, ``optimize`` and ``quads`` of ``mesh_path`` with features on and off: the same
    bytes in every output file, the same lines printed (the output names aside)."""
    printed = {}
    for mode, flag in (("on", []), ("off", ["--no-features"])):
        d = tmp_path / mode
        d.mkdir()
        cage = d / "cage.obj"
        printed[mode] = run(capsys, "layout", "--mesh", mesh_path, "--out", cage,
                            "--patches", patches, *flag)  # fmt: skip
        run(capsys, "optimize", "--mesh", mesh_path, "--layout", cage, "--out", d / "opt",
            "--iterations", 4, "--no-pictures", "--quiet", *flag)  # fmt: skip
        printed[mode] += run(capsys, "quads", "--mesh", mesh_path, "--embedding",
                             d / "opt" / "optimized.json", "--out", d / "q.obj", "--quads", 100,
                             "--quiet", *flag)  # fmt: skip
    on, off = tmp_path / "on", tmp_path / "off"
    assert printed["on"].replace(str(on), "") == printed["off"].replace(str(off), "")
    assert "crease" not in printed["on"]
    files = sorted(p.relative_to(on) for p in on.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(off) for p in off.rglob("*") if p.is_file())
    assert {"cage.obj", "q.obj", "q.quads.json"} <= {str(f) for f in files}
    for f in files:
        a, b = (on / f).read_bytes(), (off / f).read_bytes()
        if f.name in TIMED:
            a, b = (without_times(json.loads(x)) for x in (a, b))
        assert a == b, f


def test_an_icosphere_gives_the_same_bytes_with_features_on_and_off(tmp_path, capsys):
    mesh = TriMesh(*shapes.icosphere(2))
    assert detect_features(mesh).num_edges == 0  # smooth: no crease above the angle
    write_mesh(tmp_path / "sphere.obj", mesh.V, mesh.F)
    on_and_off(tmp_path, capsys, tmp_path / "sphere.obj", patches=12)


@pytest.mark.slow
def test_the_remeshed_bunny_gives_the_same_bytes_with_features_on_and_off(tmp_path, capsys):
    from evaluation.cases import bunny_mesh

    mesh = bunny_mesh(3000)
    # dihedral angles above 35 degrees exist, but only as folds the filter drops
    assert (
        detect_features(mesh, min_length=0, min_mean_angle=0, max_corner_fraction=1).num_edges > 0
    )
    assert detect_features(mesh).num_edges == 0
    write_mesh(tmp_path / "bunny.obj", mesh.V, mesh.F)
    on_and_off(tmp_path, capsys, tmp_path / "bunny.obj", patches=40)


@pytest.fixture
def box(tmp_path):
    """The 3 x 3 box (unit quads, 12 edges of 90 degrees) and a 2 x 2-per-side cube cage."""
    V, Q = cube_quads(3)
    write_mesh(tmp_path / "box.obj", *quad_triangles(V, Q))
    save_cage(tmp_path / "cage.obj", *cube_cage(k=2, fit_to=V))
    return tmp_path


def test_a_run_at_another_feature_angle_does_not_resume_as_a_default_one(box, capsys):
    base = ["optimize", "--mesh", box / "box.obj", "--layout", box / "cage.obj"]
    base += ["--out", box / "out", "--no-pictures", "--quiet", "--iterations"]
    run(capsys, *base, 4, "--feature-angle", 40)
    run(capsys, *base, 6, "--feature-angle", 40, "--resume")
    assert main([str(a) for a in [*base, 8, "--resume"]]) == 2
    err = capsys.readouterr().err.strip()
    assert "feature_angle" in err and len(err.splitlines()) == 1


def test_quadriflow_peer_is_preserve_sharp_only_on_a_surface_with_creases(box, capsys):
    sphere = TriMesh(*shapes.icosphere(2))
    write_mesh(box / "sphere.obj", sphere.V, sphere.F)
    for mesh, flag, sharp in (("box", [], True), ("box", ["--no-features"], False),
                              ("sphere", [], False)):  # fmt: skip
        out = box / f"{mesh}{len(flag)}.obj"
        said = run(capsys, "baseline", "quadriflow", "--mesh", box / f"{mesh}.obj", "--quads", 150,
                   "--out", out, *flag)  # fmt: skip
        report = json.loads(out.with_suffix(".quadriflow.json").read_text())
        assert report["sharp"] is sharp and ("preserve-sharp on" in said) is sharp


def test_quads_reports_coverage_of_any_embedding_unless_features_are_off(box, capsys):
    """An embedding optimized without features on the box: ``quads`` measures the box's creases
    all the same (the report is of the surface), and says nothing with ``--no-features``."""
    run(capsys, "optimize", "--mesh", box / "box.obj", "--layout", box / "cage.obj", "--out",
        box / "plain", "--iterations", 4, "--no-pictures", "--quiet", "--no-features")  # fmt: skip
    quads = ["quads", "--mesh", box / "box.obj", "--embedding", box / "plain" / "optimized.json"]
    quads += ["--quads", 200, "--quiet", "--out"]
    assert "creases: " in run(capsys, *quads, box / "a.obj")
    assert "crease" not in run(capsys, *quads, box / "b.obj", "--no-features")
    assert 0 < json.loads((box / "a.quads.json").read_text())["creases"]["coverage"] <= 1
    assert "creases" not in json.loads((box / "b.quads.json").read_text())


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["layout", "--mesh", "m.obj", "--out", "c.obj", "--creases"], "--creases"),
        (
            [
                "optimize",
                "--mesh",
                "m.obj",
                "--layout",
                "c.obj",
                "--out",
                "o",
                "--crease-constraints",
            ],
            "--crease-constraints",
        ),  # fmt: skip
        (
            [
                "baseline",
                "quadriflow",
                "--mesh",
                "m.obj",
                "--quads",
                "9",
                "--out",
                "q.obj",
                "--sharp",
            ],
            "--sharp",
        ),  # fmt: skip
    ],
)
def test_old_feature_flags_are_accepted_with_one_notice(argv, flag, capsys):
    args = build_parser().parse_args(argv)
    assert args.features and args.feature_angle is None and not hasattr(args, "creases")
    err = capsys.readouterr().err
    assert err == (
        f"layoutopt: warning: {flag} is deprecated and does nothing: features are on by default "
        "(--no-features turns them off)\n"
    )


def test_feature_curves_remember_their_angle(box):
    mesh = load_mesh(box / "box.obj")
    assert detect_features(mesh, 40.0).angle == 40.0 and detect_features(mesh).angle == 35.0
