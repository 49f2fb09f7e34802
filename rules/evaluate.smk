# Stage 4: the quality of each method's quad mesh, and the per-shape figures.


rule evaluate:
    # Printed straight into the output, which Snakemake removes when the job fails or is
    # terminated (see rule check).
    input:
        mesh=shape_file("mesh.obj"),
        quads=f"{OUT}/{{shape}}/quads/{{method}}.obj",
    output:
        f"{OUT}/{{shape}}/evaluate/{{method}}.json",
    params:
        features=feature_args,
    log:
        f"{OUT}/{{shape}}/logs/evaluate_{{method}}.log",
    benchmark:
        f"{OUT}/benchmarks/evaluate/{{shape}}/{{method}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt evaluate --mesh {input.mesh:q} --quads {input.quads:q} --json"
        " {params.features:q} --threads {threads} > {output:q} 2> {log:q}"


rule figures:
    input:
        quads=lambda wildcards: [
            f"{OUT}/{wildcards.shape}/quads/{m}.obj" for m in methods_of(wildcards.shape)
        ],
        history=shape_file("optimized/history.json"),
    output:
        histograms=report(
            f"{OUT}/{{shape}}/figures/quality.png",
            category=report_category["evaluate"],
            subcategory="{shape}",
            caption="../report/quality.rst",
        ),
        renders=report(
            f"{OUT}/{{shape}}/figures/quads.png",
            category=report_category["quads"],
            subcategory="{shape}",
            caption="../report/quads.rst",
        ),
        side=report(
            f"{OUT}/{{shape}}/figures/quads_side.png",
            category=report_category["quads"],
            subcategory="{shape}",
            caption="../report/quads_side.rst",
        ),
        worst=report(
            f"{OUT}/{{shape}}/figures/quads_worst.png",
            category=report_category["quads"],
            subcategory="{shape}",
            caption="../report/quads_worst.rst",
        ),
        viewer=report(
            f"{OUT}/{{shape}}/figures/viewer.html",
            category=report_category["viewer"],
            subcategory="{shape}",
            caption="../report/viewer.rst",
        ),
    params:
        names=lambda wildcards: methods_of(wildcards.shape),
    log:
        f"{OUT}/{{shape}}/logs/figures.log",
    benchmark:
        f"{OUT}/benchmarks/figures/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "python -m pipeline.figures --names {params.names:q} --quads {input.quads:q}"
        " --history {input.history:q} --title {wildcards.shape:q}"
        " --histograms {output.histograms:q} --renders {output.renders:q}"
        " --renders-side {output.side:q} --renders-worst {output.worst:q} > {log:q} 2>&1"
        " && python -m pipeline.viewer --names {params.names:q} --quads {input.quads:q}"
        " --title {wildcards.shape:q} --out {output.viewer:q} >> {log:q} 2>&1"
