# layoutopt pipeline: isotropic remeshing -> layout initialization -> (multi-resolution) embedding
# optimization -> integer-grid quad extraction, with the Laplacian-smoothed, unoptimized and
# QuadriFlow baselines at the same resolution -> evaluation -> co-segmentation transfer between
# the configured pairs of shapes -> figures and report.
#
# Every rule reads and writes only its declared files and declares its threads and resources, so
# the same Snakefile scales out through Snakemake's executors (profiles/ has a cluster example).
#
#   snakemake --cores 2                       # config/default.yaml: built-in shapes
#   snakemake --cores 2 --configfile my.yaml  # your meshes (replaces the default config)
#   snakemake --report results/report.html    # the HTML report of the last run

import sys
from pathlib import Path

from snakemake.utils import validate

from pipeline.config import ConfigError, check_config, usable_pairs, usable_shapes


if not workflow.config_settings.configfiles:
    configfile: "config/default.yaml"


try:
    check_config(config, "config/schema.yaml")
    validate(config, "config/schema.yaml")  # fills in the schema's defaults
    SHAPES, skipped = usable_shapes(config, config["skip_missing"])
    PAIRS, skipped_pairs = usable_pairs(config, SHAPES)
except ConfigError as exc:
    print(f"config: {exc}", file=sys.stderr)
    sys.exit(1)
for line in skipped + skipped_pairs:
    print(line, file=sys.stderr)

OUT = config["results"]

#: Quad meshes compared per shape: ours (optimized), the Laplacian-smoothed and the unoptimized
#: layouts with our chord integers, and QuadriFlow at our quad count.
METHODS = ["ours", "laplacian", "unoptimized", "quadriflow"]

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
}


wildcard_constraints:
    shape="[A-Za-z0-9_-]+",
    pair="[A-Za-z0-9_-]+",
    method="|".join(METHODS),


def setting(shape, group):
    return {**config.get(group, {}), **SHAPES[shape].get(group, {})}


def source_input(wildcards):
    src = SHAPES[wildcards.shape]["source"]
    return [] if src.startswith("builtin:") else [src]


def mesh_args(wildcards):
    s = SHAPES[wildcards.shape]
    args = [f"--source {s['source']}"]
    for key in ("faces", "noise", "seed"):
        if key in s:
            args.append(f"--{key} {s[key]}")
    return " ".join(args)


def layout_spec(wildcards):
    return SHAPES[wildcards.shape].get("layout", {"method": "auto"})


def layout_input(wildcards):
    lay = layout_spec(wildcards)
    return [lay["path"]] if lay["method"] in ("file", "from_quads") else []


def layout_args(wildcards):
    lay = layout_spec(wildcards)
    if lay["method"] == "file":
        return ""
    args = [f"--method {lay['method']}"]
    if lay["method"] == "from_quads":
        args.append(f"--from-quads {lay['path']}")
    for key in ("patches", "max_deviation", "k", "perturb", "seed"):
        if key in lay:
            args.append(f"--{key.replace('_', '-')} {lay[key]}")
    return " ".join(args)


def optimize_args(wildcards):
    opt = setting(wildcards.shape, "optimize")
    return " ".join(f"--{k.replace('_', '-')} {opt[k]}" for k in OPTIMIZE_KEYS if k in opt)


def quads_args(wildcards):
    q = setting(wildcards.shape, "quads")
    if "edge_length" in q:
        return f"--edge-length {q['edge_length']}"
    return f"--quads {q.get('quads', 3000)}"


def methods_of(shape):
    if setting(shape, "quads").get("quadriflow", True):
        return METHODS
    return [m for m in METHODS if m != "quadriflow"]


def shape_outputs(pattern):
    return [pattern.format(shape=s, method=m) for s in SHAPES for m in methods_of(s)]


rule all:
    input:
        f"{OUT}/summary.json",
        f"{OUT}/report.md",
        expand(f"{OUT}/{{shape}}/initial.png", shape=SHAPES),
        expand(f"{OUT}/{{shape}}/figures/quality.png", shape=SHAPES),
        expand(f"{OUT}/pairs/{{pair}}/segmentation.png", pair=PAIRS),
        # the per-method metrics are targets too: deleting one reruns it and the report only
        shape_outputs(f"{OUT}/{{shape}}/evaluate/{{method}}.json"),


rule mesh:
    input:
        source_input,
    output:
        f"{OUT}/{{shape}}/mesh.obj",
    params:
        args=mesh_args,
    log:
        f"{OUT}/{{shape}}/logs/mesh.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/mesh.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "python -m pipeline.prepare_mesh {params.args} --out {output} 2> {log}"


rule layout:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        given=layout_input,
    output:
        f"{OUT}/{{shape}}/layout_initial.obj",
    params:
        args=layout_args,
        given_cage=lambda wildcards: layout_spec(wildcards)["method"] == "file",
    log:
        f"{OUT}/{{shape}}/logs/layout.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/layout.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=20,
    shell:
        "if [ {params.given_cage} = True ]; then cp {input.given} {output}; else"
        " layoutopt layout --mesh {input.mesh} {params.args} --out {output} --threads {threads};"
        " fi > {log} 2>&1"


rule check:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        layout=f"{OUT}/{{shape}}/layout_initial.obj",
    output:
        f"{OUT}/{{shape}}/check.json",
    log:
        f"{OUT}/{{shape}}/logs/check.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "layoutopt check --mesh {input.mesh} --layout {input.layout} --threads {threads}"
        " --json > {output}.tmp 2> {log} && mv {output}.tmp {output}"


rule render_initial:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        layout=f"{OUT}/{{shape}}/layout_initial.obj",
    output:
        report(
            f"{OUT}/{{shape}}/initial.png",
            category=report_category["layout"],
            subcategory="{shape}",
            caption="report/initial.rst",
        ),
    log:
        f"{OUT}/{{shape}}/logs/render_initial.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "layoutopt render --mesh {input.mesh} --layout {input.layout} --out {output}"
        " --threads {threads} 2> {log}"


rule optimize:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        layout=f"{OUT}/{{shape}}/layout_initial.obj",
        check=f"{OUT}/{{shape}}/check.json",
    output:
        initial=f"{OUT}/{{shape}}/optimized/initial.json",
        embedding=f"{OUT}/{{shape}}/optimized/optimized.json",
        cage=f"{OUT}/{{shape}}/optimized/optimized.obj",
        overlay=f"{OUT}/{{shape}}/optimized/overlay.obj",
        history=f"{OUT}/{{shape}}/optimized/history.json",
        before=report(
            f"{OUT}/{{shape}}/optimized/before.png",
            category=report_category["optimize"],
            subcategory="{shape}",
            caption="report/before.rst",
        ),
        after=report(
            f"{OUT}/{{shape}}/optimized/after.png",
            category=report_category["optimize"],
            subcategory="{shape}",
            caption="report/after.rst",
        ),
    params:
        args=optimize_args,
        folder=lambda wildcards, output: str(Path(output.embedding).parent),
    log:
        f"{OUT}/{{shape}}/logs/optimize.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/optimize.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=120,
    shell:
        # --resume continues a checkpoint an interrupted job left; --restart-other starts over
        # when inputs or options changed since (Snakemake reruns the job then).
        "layoutopt optimize --mesh {input.mesh} --layout {input.layout} --out {params.folder}"
        " {params.args} --threads {threads} --resume --restart-other --quiet 2> {log}"


rule quads:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        embedding=f"{OUT}/{{shape}}/optimized/optimized.json",
    output:
        quads=f"{OUT}/{{shape}}/quads/ours.obj",
        sidecar=f"{OUT}/{{shape}}/quads/ours.quads.json",
    params:
        args=quads_args,
    log:
        f"{OUT}/{{shape}}/logs/quads_ours.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/quads_ours.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=20,
    shell:
        "layoutopt quads --mesh {input.mesh} --embedding {input.embedding} --out {output.quads}"
        " {params.args} --threads {threads} --quiet > {log} 2>&1"


rule baseline_laplacian:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        initial=f"{OUT}/{{shape}}/optimized/initial.json",
    output:
        f"{OUT}/{{shape}}/laplacian/laplacian.json",
    params:
        folder=lambda wildcards, output: str(Path(output[0]).parent),
    log:
        f"{OUT}/{{shape}}/logs/baseline_laplacian.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=20,
    shell:
        "layoutopt baseline laplacian --mesh {input.mesh} --layout {input.initial}"
        " --out {params.folder} --threads {threads} > {log} 2>&1"


def same_grid_embedding(wildcards):
    name = {"laplacian": "laplacian/laplacian.json", "unoptimized": "optimized/initial.json"}
    return f"{OUT}/{wildcards.shape}/{name[wildcards.baseline]}"


rule quads_same_grids:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        embedding=same_grid_embedding,
        ours=f"{OUT}/{{shape}}/quads/ours.obj",
        sidecar=f"{OUT}/{{shape}}/quads/ours.quads.json",
    output:
        f"{OUT}/{{shape}}/quads/{{baseline}}.obj",
    wildcard_constraints:
        baseline="laplacian|unoptimized",
    log:
        f"{OUT}/{{shape}}/logs/quads_{{baseline}}.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=20,
    shell:
        "layoutopt quads --mesh {input.mesh} --embedding {input.embedding} --out {output}"
        " --same-grids-as {input.ours} --threads {threads} --quiet > {log} 2>&1"


rule quadriflow:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        ours=f"{OUT}/{{shape}}/quads/ours.obj",
    output:
        f"{OUT}/{{shape}}/quads/quadriflow.obj",
    log:
        f"{OUT}/{{shape}}/logs/quadriflow.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/quadriflow.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=30,
    shell:
        "layoutopt baseline quadriflow --mesh {input.mesh} --like {input.ours} --out {output}"
        " --threads {threads} > {log} 2>&1"


rule evaluate:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        quads=f"{OUT}/{{shape}}/quads/{{method}}.obj",
    output:
        f"{OUT}/{{shape}}/evaluate/{{method}}.json",
    log:
        f"{OUT}/{{shape}}/logs/evaluate_{{method}}.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        "layoutopt evaluate --mesh {input.mesh} --quads {input.quads} --json --threads {threads}"
        " > {output}.tmp 2> {log} && mv {output}.tmp {output}"


rule figures:
    input:
        quads=lambda wildcards: [
            f"{OUT}/{wildcards.shape}/quads/{m}.obj" for m in methods_of(wildcards.shape)
        ],
        history=f"{OUT}/{{shape}}/optimized/history.json",
    output:
        histograms=report(
            f"{OUT}/{{shape}}/figures/quality.png",
            category=report_category["evaluate"],
            subcategory="{shape}",
            caption="report/quality.rst",
        ),
        renders=report(
            f"{OUT}/{{shape}}/figures/quads.png",
            category=report_category["quads"],
            subcategory="{shape}",
            caption="report/quads.rst",
        ),
    params:
        names=lambda wildcards: " ".join(methods_of(wildcards.shape)),
    log:
        f"{OUT}/{{shape}}/logs/figures.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        "python -m pipeline.figures --names {params.names} --quads {input.quads}"
        " --history {input.history} --title {wildcards.shape} --histograms {output.histograms}"
        " --renders {output.renders} > {log} 2>&1"


def pair_file(side, name):
    """``name`` in the folder of the pair's shape ``side`` (a or b)."""
    return lambda wildcards: f"{OUT}/{PAIRS[wildcards.pair][side]}/{name}"


def correspond_args(wildcards):
    p = PAIRS[wildcards.pair]
    args = [f"--segments {p.get('k', 8)}"]
    for key in ("iterations", "w_align"):
        if key in p:
            args.append(f"--{key.replace('_', '-')} {p[key]}")
    return " ".join(args)


rule correspond:
    input:
        mesh_a=pair_file("a", "mesh.obj"),
        mesh_b=pair_file("b", "mesh.obj"),
        # the layout of shape a as it starts; correspond optimizes it on both surfaces
        layout=pair_file("a", "optimized/initial.json"),
    output:
        summary=f"{OUT}/pairs/{{pair}}/summary.json",
        maps=f"{OUT}/pairs/{{pair}}/maps.npz",
        picture=report(
            f"{OUT}/pairs/{{pair}}/segmentation.png",
            category=report_category["correspond"],
            subcategory="{pair}",
            caption="report/segmentation.rst",
        ),
    params:
        args=correspond_args,
        folder=lambda wildcards, output: str(Path(output.summary).parent),
    log:
        f"{OUT}/pairs/{{pair}}/correspond.log",
    benchmark:
        f"{OUT}/pairs/{{pair}}/benchmark.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=4000,
        runtime=60,
    shell:
        "layoutopt correspond --mesh-a {input.mesh_a} --mesh-b {input.mesh_b}"
        " --layout {input.layout} --out {params.folder} {params.args} --threads {threads}"
        " > {log} 2>&1"


rule summary:
    input:
        checks=expand(f"{OUT}/{{shape}}/check.json", shape=SHAPES),
        histories=expand(f"{OUT}/{{shape}}/optimized/history.json", shape=SHAPES),
    output:
        f"{OUT}/summary.json",
    params:
        shapes=" ".join(SHAPES),
    log:
        f"{OUT}/logs/summary.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "python -m pipeline.summarize --shapes {params.shapes} --checks {input.checks}"
        " --histories {input.histories} --out {output} > {log} 2>&1"


rule report:
    input:
        summary=f"{OUT}/summary.json",
        evaluations=shape_outputs(f"{OUT}/{{shape}}/evaluate/{{method}}.json"),
        histories=expand(f"{OUT}/{{shape}}/optimized/history.json", shape=SHAPES),
        pairs=expand(f"{OUT}/pairs/{{pair}}/summary.json", pair=PAIRS),
    output:
        report(
            f"{OUT}/report.md",
            category=report_category["evaluate"],
            caption="report/tables.rst",
        ),
    params:
        shapes=" ".join(SHAPES),
        pairs=lambda wildcards, input: " ".join(f"--pairs {f}" for f in input.pairs),
    log:
        f"{OUT}/logs/report.log",
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "python -m pipeline.report --shapes {params.shapes} --summary {input.summary}"
        " --evaluations {input.evaluations} --histories {input.histories} {params.pairs}"
        " --out {output} > {log} 2>&1"
