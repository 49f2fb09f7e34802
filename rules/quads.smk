# Stage 3: quad meshes: ours from the optimized embedding, ours after the quantized stage, the
# Laplacian-smoothed and the unoptimized layouts with our chord integers, and QuadriFlow at our
# quad count.


rule quads:
    input:
        mesh=shape_file("mesh.obj"),
        embedding=shape_file("optimized/optimized.json"),
    output:
        quads=f"{OUT}/{{shape}}/quads/ours.obj",
        sidecar=f"{OUT}/{{shape}}/quads/ours.quads.json",
    params:
        args=quads_args,
    log:
        f"{OUT}/{{shape}}/logs/quads_ours.log",
    benchmark:
        f"{OUT}/benchmarks/quads/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt quads --mesh {input.mesh:q} --embedding {input.embedding:q}"
        " --out {output.quads:q} {params.args:q} --threads {threads} --quiet > {log:q} 2>&1"


rule quads_quantized:
    # ours' chord integers, then the quantized stage (docs/evaluation.md): the same quad count
    input:
        mesh=shape_file("mesh.obj"),
        embedding=shape_file("optimized/optimized.json"),
        ours=shape_file("quads/ours.obj"),
        sidecar=shape_file("quads/ours.quads.json"),
    output:
        quads=f"{OUT}/{{shape}}/quads/quantized.obj",
        sidecar=f"{OUT}/{{shape}}/quads/quantized.quads.json",
        embedding=f"{OUT}/{{shape}}/quads/quantized.quantized.json",
    params:
        features=feature_args,
    log:
        f"{OUT}/{{shape}}/logs/quads_quantized.log",
    benchmark:
        f"{OUT}/benchmarks/quads_quantized/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt quads --mesh {input.mesh:q} --embedding {input.embedding:q}"
        " --out {output.quads:q} --same-grids-as {input.ours:q} --quantize"
        " {params.features:q} --threads {threads} --quiet > {log:q} 2>&1"


rule baseline_laplacian:
    input:
        mesh=shape_file("mesh.obj"),
        initial=shape_file("optimized/initial.json"),
    # every file of the result, so that Snakemake removes all of them when the job is killed
    output:
        f"{OUT}/{{shape}}/laplacian/laplacian.json",
        f"{OUT}/{{shape}}/laplacian/laplacian.obj",
        f"{OUT}/{{shape}}/laplacian/laplacian_report.json",
    params:
        folder=lambda wildcards, output: os.path.dirname(output[0]),
    log:
        f"{OUT}/{{shape}}/logs/baseline_laplacian.log",
    benchmark:
        f"{OUT}/benchmarks/baseline_laplacian/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt baseline laplacian --mesh {input.mesh:q} --layout {input.initial:q}"
        " --out {params.folder:q} --threads {threads} > {log:q} 2>&1"


rule quads_same_grids:
    input:
        mesh=shape_file("mesh.obj"),
        embedding=same_grid_embedding,
        ours=shape_file("quads/ours.obj"),
        sidecar=shape_file("quads/ours.quads.json"),
    output:
        quads=f"{OUT}/{{shape}}/quads/{{baseline}}.obj",
        sidecar=f"{OUT}/{{shape}}/quads/{{baseline}}.quads.json",
    wildcard_constraints:
        baseline="laplacian|unoptimized",
    params:
        features=feature_args,
    log:
        f"{OUT}/{{shape}}/logs/quads_{{baseline}}.log",
    benchmark:
        f"{OUT}/benchmarks/quads_same_grids/{{shape}}/{{baseline}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt quads --mesh {input.mesh:q} --embedding {input.embedding:q}"
        " --out {output.quads:q} --same-grids-as {input.ours:q} {params.features:q}"
        " --threads {threads} --quiet > {log:q} 2>&1"


rule quadriflow:
    input:
        mesh=shape_file("mesh.obj"),
        ours=shape_file("quads/ours.obj"),
    output:
        quads=f"{OUT}/{{shape}}/quads/quadriflow.obj",
        report=f"{OUT}/{{shape}}/quads/quadriflow.quadriflow.json",
    params:
        # preserve-sharp when the surface has creases: the fair peer of ours
        features=feature_args,
    log:
        f"{OUT}/{{shape}}/logs/quadriflow.log",
    benchmark:
        f"{OUT}/benchmarks/quadriflow/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt baseline quadriflow --mesh {input.mesh:q} --like {input.ours:q}"
        " --out {output.quads:q} {params.features:q} --threads {threads} > {log:q} 2>&1"
