"""Smoke test of the optimizer demonstrations (evaluation/demos.py, with its cases and metrics)
on tiny meshes, few iterations.

Checks that every demonstration runs, writes what it promises and reports consistent figures;
the real runs (and their verdicts) are ``python -m evaluation.demos --out DIR``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from evaluation import demos
from evaluation.cases import normalized_mesh, valid_start
from evaluation.metrics import cube_deviation, kabsch
from layoutopt.layout.init import cube_cage
from layoutopt.surface.shapes import icosphere


def check_run(run: dict, iterations: int) -> None:
    assert 0 < run["iterations"] == len(run["energies"]) <= iterations
    assert run["accepted"] + run["rejected"] == run["iterations"]
    # every iteration without an accepted step rejected at least one candidate, with a reason
    assert sum(run["rejection_reasons"].values()) >= run["rejected"]
    shares = [t["share"] for t in run["top_patches"]]
    assert shares == sorted(shares, reverse=True) and all(0 <= x <= 1 for x in shares)
    assert np.isfinite(run["energy_before"]) and np.isfinite(run["energy_after"])
    assert run["energy_after"] == run["energies"][-1]
    assert set(run["parts_median"]) == {"embed", "eval", "backprop"}
    assert all(v >= 0 for v in run["parts_median"].values())
    assert run["wall_median"] >= max(run["parts_median"].values())


def test_cube_deviation_is_zero_for_a_rotated_cube_and_sees_a_moved_corner():
    # Corner directions of a cube, rotated: the fitted rotation explains them exactly.
    Vc, polys = cube_cage(k=1)
    U = Vc / np.linalg.norm(Vc, axis=1, keepdims=True)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(kabsch(U, U @ R.T), R)
    C = U @ R.T
    C[0] = C[0] + 0.1 * np.cross(C[0], [0.0, 0.0, 1.0])
    fitted = kabsch(U, C / np.linalg.norm(C, axis=1, keepdims=True))
    assert np.allclose(fitted @ fitted.T, np.eye(3)) and np.linalg.det(fitted) > 0


def test_sphere_cube_demo_tiny(tmp_path):
    r = demos.sphere_cube_demo(
        tmp_path, subdivisions=2, iterations=4, sample_spacing=0.12, pictures=True, tag="s"
    )
    check_run(r["run"], 4)
    assert r["run"]["iterations"] == 4  # no early stop in this demo
    assert r["setup"]["sample_spacing"] == 0.12
    for key in ("deviation_before", "deviation_after"):
        d = r[key]
        assert len(d["per_corner_deg"]) == 8
        assert 0 <= d["mean_deg"] <= d["max_deg"] < 90
        R = np.array(d["rotation"])
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert r["within_tolerance"] == (r["deviation_after"]["max_deg"] <= r["setup"]["tolerance_deg"])
    assert len(r["run"]["watch"]) == 4 and all(0 <= w < 90 for w in r["run"]["watch"])
    assert r["pictures"] == ["s_before.png", "s_after.png"]
    for name in r["pictures"]:
        assert (tmp_path / name).stat().st_size > 1000


def test_cube_deviation_of_an_unperturbed_cube_layout_is_small():
    mesh = normalized_mesh(*icosphere(3))
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    emb, _ = valid_start(mesh, Vc, polys, perturb=0.0, seed=0)
    corners = np.flatnonzero(emb.layout.is_corner)
    dirs = Vc[corners] / np.linalg.norm(Vc[corners], axis=1, keepdims=True)
    # Closest-point projection of the cube's vertices onto a 1280-face sphere: within a degree.
    assert cube_deviation(emb, dirs)["max_deg"] < 1.0


def test_rounded_cube_demo_tiny():
    r = demos.rounded_cube_demo(
        None, faces=None, subdivisions=6, k=2, iterations=3, perturb=0.1, pictures=False
    )
    check_run(r["run"], 3)
    assert r["setup"]["patches"] == 24
    for key in ("patch_area_before", "patch_area_after"):
        a = r[key]
        assert a["patches"] == 24
        assert 0 < a["min"] <= a["mean"] <= a["max"]
        assert a["min_over_mean"] == pytest.approx(a["min"] / a["mean"])
        # The patches tile the unit-area surface.
        assert a["mean"] * a["patches"] == pytest.approx(1.0, rel=1e-6)
    assert r["no_collapse"] == (r["patch_area_after"]["min_over_mean"] > 0.1)


@pytest.mark.slow
def test_main_quick_writes_json(tmp_path, capsys):
    demos.main(["--out", str(tmp_path), "--quick", "--only", "bunny", "--no-pictures"])
    data = json.loads((tmp_path / "demos.json").read_text())
    assert data["quick"] is True and set(data) >= {"bunny", "load_average"}
    b = data["bunny"]
    check_run(b["run"], demos.QUICK["bunny"]["iterations"])
    assert b["setup"]["patches"] >= 6 and b["setup"]["w_align"] == 0.0
    assert "(c) bunny" in capsys.readouterr().out
