# layoutopt pipeline. Every rule reads and writes only files and declares its threads and memory,
# so the same Snakefile scales out through Snakemake's executors (SLURM, Kubernetes, ...).
#
#   snakemake --cores 2                       # default config: built-in shapes
#   snakemake --cores 2 --configfile my.yaml  # your meshes

configfile: "config/default.yaml"

OUT = config.get("results", "results")
SHAPES = config["shapes"]


def layout_args(wildcards):
    lay = SHAPES[wildcards.shape].get("layout", {})
    args = [f"--method {lay.get('method', 'quadriflow')}"]
    for key in ("patches", "k", "perturb", "seed"):
        if key in lay:
            args.append(f"--{key} {lay[key]}")
    return " ".join(args)


def mesh_args(wildcards):
    s = SHAPES[wildcards.shape]
    args = [f"--source {s['source']}"]
    for key in ("faces", "noise", "seed"):
        if key in s:
            args.append(f"--{key} {s[key]}")
    return " ".join(args)


# Optimizer options: only the keys a config sets are passed on (global ones under `optimize:`,
# per-shape ones under the shape's `optimize:`); everything else keeps layoutopt's defaults.
OPTIMIZE_KEYS = ("iterations", "w_align", "sample_spacing")


def optimize_args(wildcards):
    opt = {**config.get("optimize", {}), **SHAPES[wildcards.shape].get("optimize", {})}
    return " ".join(f"--{k.replace('_', '-')} {opt[k]}" for k in OPTIMIZE_KEYS if k in opt)


rule all:
    input:
        f"{OUT}/summary.json",
        expand(f"{OUT}/{{shape}}/initial.png", shape=SHAPES),


rule mesh:
    output:
        f"{OUT}/{{shape}}/mesh.obj",
    params:
        args=mesh_args,
    log:
        f"{OUT}/{{shape}}/logs/mesh.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/mesh.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "python -m pipeline.prepare_mesh {params.args} --out {output} 2> {log}"


rule layout:
    input:
        f"{OUT}/{{shape}}/mesh.obj",
    output:
        f"{OUT}/{{shape}}/layout_initial.obj",
    params:
        args=layout_args,
    log:
        f"{OUT}/{{shape}}/logs/layout.log",
    benchmark:
        f"{OUT}/{{shape}}/benchmarks/layout.tsv"
    threads: 1
    resources:
        mem_mb=2000,
    shell:
        "layoutopt layout --mesh {input} {params.args} --out {output} --threads {threads} 2> {log}"


rule check:
    input:
        mesh=f"{OUT}/{{shape}}/mesh.obj",
        layout=f"{OUT}/{{shape}}/layout_initial.obj",
    output:
        f"{OUT}/{{shape}}/check.json",
    log:
        f"{OUT}/{{shape}}/logs/check.log",
    threads: 1
    resources:
        mem_mb=2000,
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
    resources:
        mem_mb=2000,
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
    resources:
        mem_mb=4000,
    shell:
        "layoutopt optimize --mesh {input.mesh} --layout {input.layout} --out {params.folder}"
        " {params.args} --threads {threads} --quiet 2> {log}"


rule summary:
    input:
        checks=expand(f"{OUT}/{{shape}}/check.json", shape=SHAPES),
        histories=expand(f"{OUT}/{{shape}}/optimized/history.json", shape=SHAPES),
    output:
        f"{OUT}/summary.json",
    params:
        shapes=" ".join(SHAPES),
    threads: 1
    resources:
        mem_mb=500,
    shell:
        "python -m pipeline.summarize --results {OUT} --shapes {params.shapes} --out {output}"
