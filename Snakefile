# layoutopt pipeline. Every rule reads and writes only its declared files and declares its threads
# and resources, so the same Snakefile scales out through Snakemake's executors (SLURM, ...).
#
#   snakemake --cores 2                       # config/default.yaml: built-in shapes
#   snakemake --cores 2 --configfile my.yaml  # your meshes (replaces the default config)
#   snakemake --report results/report.html    # the HTML report of the last run

import sys

from snakemake.utils import validate

from pipeline.config import ConfigError, check_config, usable_shapes


if not workflow.config_settings.configfiles:
    configfile: "config/default.yaml"


try:
    check_config(config, "config/schema.yaml")
    validate(config, "config/schema.yaml")  # fills in the schema's defaults
    SHAPES, skipped = usable_shapes(config, config["skip_missing"])
except ConfigError as exc:
    print(f"config: {exc}", file=sys.stderr)
    sys.exit(1)
for line in skipped:
    print(line, file=sys.stderr)

OUT = config["results"]

# Optimizer options: only the keys a config sets are passed on (global ones under `optimize:`,
# per-shape ones under the shape's `optimize:`); everything else keeps layoutopt's defaults.
OPTIMIZE_KEYS = ("iterations", "w_align", "sample_spacing")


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


def layout_input(wildcards):
    lay = SHAPES[wildcards.shape].get("layout", {})
    return [lay["path"]] if lay.get("method") == "file" else []


def layout_args(wildcards):
    lay = SHAPES[wildcards.shape].get("layout", {"method": "quadriflow"})
    if lay["method"] == "file":
        return ""
    args = [f"--method {lay['method']}"]
    for key in ("patches", "k", "perturb", "seed"):
        if key in lay:
            args.append(f"--{key} {lay[key]}")
    return " ".join(args)


def optimize_args(wildcards):
    opt = {**config.get("optimize", {}), **SHAPES[wildcards.shape].get("optimize", {})}
    return " ".join(f"--{k.replace('_', '-')} {opt[k]}" for k in OPTIMIZE_KEYS if k in opt)


rule all:
    input:
        f"{OUT}/summary.json",
        expand(f"{OUT}/{{shape}}/initial.png", shape=SHAPES),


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
        cage=layout_input,
    output:
        f"{OUT}/{{shape}}/layout_initial.obj",
    params:
        args=layout_args,
    log:
        f"{OUT}/{{shape}}/logs/layout.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/layout.tsv"
    threads: 1
    conda:
        "envs/layoutopt.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "if [ -n '{input.cage}' ]; then cp {input.cage} {output}; else"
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
        f"{OUT}/{{shape}}/initial.png",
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
        embedding=f"{OUT}/{{shape}}/optimized/optimized.json",
        cage=f"{OUT}/{{shape}}/optimized/optimized.obj",
        overlay=f"{OUT}/{{shape}}/optimized/overlay.obj",
        history=f"{OUT}/{{shape}}/optimized/history.json",
        before=f"{OUT}/{{shape}}/optimized/before.png",
        after=f"{OUT}/{{shape}}/optimized/after.png",
    params:
        args=optimize_args,
        folder=lambda wildcards: f"{OUT}/{wildcards.shape}/optimized",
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
        "layoutopt optimize --mesh {input.mesh} --layout {input.layout} --out {params.folder}"
        " {params.args} --threads {threads} --resume --restart-other --quiet 2> {log}"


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
        " --histories {input.histories} --out {output}"
        " > {log} 2>&1"
