# The configuration, read once, and the helpers the rules share: each command's arguments come
# as a list of words that the rules pass with `:q`, so a path with spaces, quotes or `$` reaches
# the program as one word and no shell interprets it.

import json
import os
import sys
from pathlib import Path

from pipeline.config import ConfigError, read_config


try:
    # the main process checks the source meshes; a job's own Snakemake process need not again
    PLAN = read_config(
        config,
        os.path.join(workflow.basedir, "config", "schema.yaml"),
        inspect_sources=workflow.is_main_process,
    )
except ConfigError as exc:
    print(f"config: {exc}", file=sys.stderr)
    sys.exit(1)
if workflow.is_main_process:
    for line in PLAN.notes:
        print(line, file=sys.stderr)

OUT = PLAN.results
SHAPES = PLAN.shapes
PAIRS = PLAN.pairs
COLLECTIONS = PLAN.collections

#: The software of all the rules, with --use-conda (the package and its pinned dependencies).
ENV = "../envs/layoutopt.yaml"

#: Quad meshes compared per shape: ours (optimized), ours after the quantized stage, the
#: Laplacian-smoothed and the unoptimized layouts with our chord integers, and QuadriFlow at our
#: quad count.
METHODS = ["ours", "quantized", "laplacian", "unoptimized", "quadriflow"]

# Optimizer options: only the keys a config sets are passed on (global ones under `optimize:`,
# per-shape ones under the shape's `optimize:`); everything else keeps layoutopt's defaults.
OPTIMIZE_KEYS = (
    "iterations",
    "w_align",
    "w_corner",
    "sample_spacing",
    "coarse_faces",
    "refine_iterations",
)

report_category = {
    "layout": "1. layouts",
    "optimize": "2. optimization",
    "quads": "3. quad meshes",
    "evaluate": "4. evaluation",
    "correspond": "5. correspondence",
    "tables": "0. tables",
    "viewer": "6. interactive views",
}


def setting(shape, group):
    return PLAN.setting(config, shape, group)


def options(values, keys):
    """``--key value`` words for each of ``keys`` that ``values`` sets (``_`` becomes ``-``)."""
    words = []
    for key in keys:
        if key in values:
            words += [f"--{key.replace('_', '-')}", str(values[key])]
    return words


def feature_args(wildcards):
    """The shape's sharp-feature options (``features``), the same for each of its commands."""
    return PLAN.feature_args(config, wildcards.shape)


def shape_file(name):
    """``name`` in the shape's results folder, as an input function."""
    return lambda wildcards: f"{OUT}/{wildcards.shape}/{name}"


def methods_of(shape):
    q = setting(shape, "quads")
    return [m for m in METHODS if q.get(m, True)]


def shape_outputs(pattern):
    return [pattern.format(shape=s, method=m) for s in SHAPES for m in methods_of(s)]


# ---- layout stage (rules/layout.smk)


def source_input(wildcards):
    src = SHAPES[wildcards.shape]["source"]
    return [] if src.startswith("builtin:") else [src]


def mesh_args(wildcards):
    s = SHAPES[wildcards.shape]
    return ["--source", s["source"], *options(s, ("faces", "noise", "seed"))]


def layout_spec(wildcards):
    return SHAPES[wildcards.shape].get("layout", {"method": "auto"})


def layout_input(wildcards):
    lay = layout_spec(wildcards)
    return [lay["path"]] if lay["method"] in ("file", "from_quads") else []


def layout_command(wildcards, input, output, threads):
    """The user's own cage is copied; every other method is ``layoutopt layout``."""
    lay = layout_spec(wildcards)
    if lay["method"] == "file":
        return ["cp", "--", input.given[0], output[0]]
    words = ["layoutopt", "layout", "--mesh", input.mesh, "--out", output[0]]
    words += ["--method", lay["method"]]
    if lay["method"] == "from_quads":
        words += ["--from-quads", lay["path"]]
    words += options(lay, ("patches", "max_deviation", "k", "perturb", "seed"))
    if lay["method"] == "auto":  # the one method that follows the creases
        words += feature_args(wildcards)
    return [*words, "--threads", str(threads)]


# ---- optimize stage (rules/optimize.smk)


def optimize_args(wildcards):
    return [*options(setting(wildcards.shape, "optimize"), OPTIMIZE_KEYS), *feature_args(wildcards)]


# ---- quads stage (rules/quads.smk)


def quads_args(wildcards):
    q = setting(wildcards.shape, "quads")
    if "edge_length" in q:
        return ["--edge-length", str(q["edge_length"]), *feature_args(wildcards)]
    return ["--quads", str(q["quads"]), *feature_args(wildcards)]


def same_grid_embedding(wildcards):
    name = {"laplacian": "laplacian/laplacian.json", "unoptimized": "optimized/initial.json"}
    return f"{OUT}/{wildcards.shape}/{name[wildcards.baseline]}"


# ---- correspond stage (rules/correspond.smk)


def pair_file(side, name):
    """``name`` in the folder of the pair's shape ``side`` (a or b)."""
    return lambda wildcards: f"{OUT}/{PAIRS[wildcards.pair][side]}/{name}"


def compatible_quads_args(entry, shape):
    """The size option of the compatible quad meshes of a pair or collection: its own ``quads``,
    else the quads setting of ``shape`` (a pair's a, a collection's reference)."""
    if "quads" in entry:
        return ["--quads", str(entry["quads"])]
    q = setting(shape, "quads")
    if "edge_length" in q:
        return ["--edge-length", str(q["edge_length"])]
    return ["--quads", str(q["quads"])]


def correspond_args(wildcards):
    p = PLAN.pair(wildcards.pair)
    return [
        "--segments",
        str(p["k"]),
        *options(p, ("iterations", "w_align", "hold")),
        *compatible_quads_args(p, p["a"]),
    ]


def collection_file(name):
    """``name`` in the folder of a collection's reference shape."""
    return lambda wildcards: f"{OUT}/{COLLECTIONS[wildcards.collection]['reference']}/{name}"


def collection_meshes(wildcards):
    return [f"{OUT}/{s}/mesh.obj" for s in COLLECTIONS[wildcards.collection]["shapes"]]


def collection_args(wildcards):
    c = COLLECTIONS[wildcards.collection]
    return [
        *options(c, ("iterations", "w_align", "hold")),
        *compatible_quads_args(c, c["reference"]),
    ]


def run_spec(wildcards):
    """What ran, per shape: its source, remeshing target, layout and optimizer settings (JSON)."""
    spec = {}
    for shape, s in SHAPES.items():
        opt = setting(shape, "optimize")
        spec[shape] = {
            "source": s["source"],
            "faces": s.get("faces"),
            "layout": s.get("layout", {"method": "auto"}),
            **{k: opt[k] for k in ("iterations", "coarse_faces") if k in opt},
        }
    return json.dumps(spec)
