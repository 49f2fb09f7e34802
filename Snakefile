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


rule all:
    input:
        expand(f"{OUT}/{{shape}}/check.json", shape=SHAPES),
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
        "python -m pipeline.init_layout --mesh {input} {params.args} --out {output} 2> {log}"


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
        "layoutopt check --mesh {input.mesh} --layout {input.layout} --json > {output}.tmp 2> {log}"
        " && mv {output}.tmp {output}"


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
        "layoutopt render --mesh {input.mesh} --layout {input.layout} --out {output} 2> {log}"
