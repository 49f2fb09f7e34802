"""The pipeline's configuration without running Snakemake: the schema's numeric bounds are the
command line's (one table, ``layoutopt.cli.options.BOUNDS``), its defaults are where the rules
read them, a folder of meshes becomes shapes, and what can be checked before a job runs is."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
import yaml

from layoutopt.cli import options
from layoutopt.cli.options import BOUNDS
from pipeline.config import ConfigError, read_config

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "config" / "schema.yaml"

#: Each bounded key of the schema (a path through its objects) and its entry of BOUNDS.
SCHEMA_KEYS = {
    ("$defs", "optimize", "iterations"): "iterations",
    ("$defs", "optimize", "refine_iterations"): "refine_iterations",
    ("$defs", "optimize", "w_align"): "w_align",
    ("$defs", "optimize", "w_corner"): "w_corner",
    ("$defs", "optimize", "sample_spacing"): "sample_spacing",
    ("$defs", "shape_options", "faces"): "faces",
    ("$defs", "shape_options", "layout", "patches"): "patches",
    ("$defs", "shape_options", "layout", "k"): "k",
    ("$defs", "shape_options", "layout", "perturb"): "perturb",
    ("pairs", "k"): "segments",
    ("pairs", "iterations"): "iterations",
    ("pairs", "w_align"): "w_align",
    ("$defs", "feature_options", "angle"): "feature_angle",
}


def schema_entry(schema: dict, path: tuple[str, ...]) -> dict:
    """The schema of the key at ``path`` (through ``properties`` and a pair's entry)."""
    node = schema
    for i, part in enumerate(path):
        if part == "$defs" and i == 0:
            node = schema["$defs"]
            continue
        if part == "pairs":
            node = schema["properties"]["pairs"]["additionalProperties"]
            continue
        node = node["properties"][part] if "properties" in node else node[part]
    return node


@pytest.mark.parametrize(
    "path", SCHEMA_KEYS, ids=lambda p: ".".join(p[1:] if p[0] == "$defs" else p)
)
def test_schema_bounds_are_the_command_lines(path):
    schema = yaml.safe_load(SCHEMA.read_text())
    entry, bound = schema_entry(schema, path), BOUNDS[SCHEMA_KEYS[path]]
    assert entry["type"] == {int: "integer", float: "number"}[bound.kind]
    assert entry["minimum"] == bound.low and entry["maximum"] == bound.high
    # and the command line's parser enforces the same range
    parse = bound.parser()
    assert parse(str(bound.kind(bound.high))) == bound.high
    with pytest.raises(argparse.ArgumentTypeError, match="must be <="):
        parse(str(bound.kind(bound.high * 2)))


def test_help_reads_the_defaults_of_the_config_dataclasses():
    from layoutopt.energy.objective import ObjectiveWeights
    from layoutopt.optimize.optimizer import OptimizerConfig

    p = argparse.ArgumentParser()
    options.add_w_align(p)
    text = p.format_help().replace("\n", " ")
    assert f"(default {ObjectiveWeights().w_align:g})" in text
    assert f"(default {ObjectiveWeights().w_corner:g})" in text
    help_of = options.optimizer_default("iteration cap", "iterations") % {}
    assert help_of == f"iteration cap (default {OptimizerConfig().iterations})"


def base_config(**change) -> dict:
    cfg = {
        "results": "out",
        "shapes": {"ball": {"source": "builtin:sphere"}, "ring": {"source": "builtin:torus"}},
    }
    return {**cfg, **change}


def test_the_schemas_defaults_fill_what_the_config_leaves_out():
    plan = read_config(base_config(pairs={"p": {"a": "ball", "b": "ball2"}}, shapes={
        "ball": {"source": "builtin:sphere"},
        "ball2": {"source": "builtin:rounded_cube", "quads": {"quadriflow": False}},
    }), SCHEMA)  # fmt: skip
    assert plan.setting({}, "ball", "quads") == {
        "quads": 3000,
        "quadriflow": True,
        "quantized": True,
    }
    assert plan.setting({"quads": {"quads": 900}}, "ball2", "quads") == {
        "quads": 900,
        "quadriflow": False,
        "quantized": True,
    }
    assert plan.pair("p")["k"] == 8


def test_every_command_of_a_shape_gets_its_features_setting():
    """On by default (no option: the commands' own default angle); a shape's entry replaces the
    top-level one; ``false`` and ``{angle: DEG}`` are the commands' two knobs."""
    shapes = {
        "ball": {"source": "builtin:sphere"},
        "plain": {"source": "builtin:sphere", "features": False},
        "sharp": {"source": "builtin:sphere", "features": {"angle": 50}},
        "on": {"source": "builtin:sphere", "features": True},
    }
    for top, ball in (
        (None, []),
        (False, ["--no-features"]),
        ({"angle": 40}, ["--feature-angle", "40"]),
    ):
        cfg = base_config(shapes=shapes, **({} if top is None else {"features": top}))
        plan = read_config(cfg, SCHEMA)
        assert plan.feature_args(cfg, "ball") == ball
        assert plan.feature_args(cfg, "plain") == ["--no-features"]
        assert plan.feature_args(cfg, "sharp") == ["--feature-angle", "50"]
        assert plan.feature_args(cfg, "on") == []
    for bad in ({"angle": 200}, {"angel": 30}, "yes"):
        with pytest.raises(ConfigError, match="^features"):
            read_config(base_config(features=bad), SCHEMA)


def test_a_folder_of_meshes_becomes_shapes_and_a_broken_file_is_listed(tmp_path):
    from layoutopt.io import write_mesh
    from layoutopt.surface import shapes

    (tmp_path / "scans").mkdir()
    write_mesh(tmp_path / "scans" / "a b.obj", *shapes.icosphere(1))
    (tmp_path / "scans" / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    spec = {"glob": str(tmp_path / "scans" / "*.obj"), "faces": 500}
    plan = read_config({"shapes_from": spec}, SCHEMA)
    assert set(plan.shapes) == {"a_b"} and plan.shapes["a_b"]["faces"] == 500
    assert set(plan.failed) == {"bad"} and "bad.obj" in plan.failed["bad"]


def nonmanifold(path: Path) -> str:
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 2 5\n")
    return str(path)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"results": ""}, "results: '' should be non-empty"),
        ({"results": "/"}, "results: '/' is the file-system root; name a folder"),
        ({"shapes": {"a": {"source": "builtin:nosuchshape"}}}, "shapes.a: source: unknown built-in shape 'nosuchshape'"),
        ({"pairs": {"p": {"a": "ball", "b": "ring"}}}, "pairs.p: ball has genus 0 and ring genus 1"),
    ],
    ids=["empty-results", "root-results", "unknown-builtin", "genus-pair"],
)  # fmt: skip
def test_what_a_job_would_fail_on_fails_at_parse_time(change, message):
    with pytest.raises(ConfigError) as err:
        read_config(base_config(**change), SCHEMA)
    assert str(err.value).startswith(message)


def test_a_non_manifold_source_fails_at_parse_time(tmp_path):
    src = nonmanifold(tmp_path / "nm.obj")
    with pytest.raises(
        ConfigError, match=r"shapes.a: source: .*nm.obj: edge \(0, 1\) is non-manifold"
    ):
        read_config(base_config(shapes={"a": {"source": src}}), SCHEMA)


def test_an_unfinished_shape_is_named_with_its_jobs_error_line(tmp_path):
    from pipeline.failures import unfinished_shapes

    for name in ("done", "broken", "waiting"):
        (tmp_path / name / "logs").mkdir(parents=True)
    (tmp_path / "done" / "evaluate").mkdir()
    (tmp_path / "done" / "evaluate" / "ours.json").write_text("{}")
    (tmp_path / "broken" / "logs" / "mesh.log").write_text("")
    (tmp_path / "broken" / "logs" / "layout.log").write_text(
        "reading\nlayoutopt layout: error: patches must be at least 6, got 5\n"
    )
    assert unfinished_shapes(tmp_path, ["done", "broken", "waiting"]) == {
        "broken": "layout: layoutopt layout: error: patches must be at least 6, got 5",
        "waiting": "no job reported an error (interrupted, or not run)",
    }
