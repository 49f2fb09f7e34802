# Stage 2: the embedding optimization (its start repaired when the projection is invalid, paper
# Section 7.1) and the check of the start it used.


rule optimize:
    input:
        mesh=shape_file("mesh.obj"),
        layout=shape_file("layout_initial.obj"),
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
            caption="../report/before.rst",
        ),
        after=report(
            f"{OUT}/{{shape}}/optimized/after.png",
            category=report_category["optimize"],
            subcategory="{shape}",
            caption="../report/after.rst",
        ),
    params:
        args=optimize_args,
        folder=lambda wildcards, output: os.path.dirname(output.embedding),
    log:
        f"{OUT}/{{shape}}/logs/optimize.log",
    benchmark:
        f"{OUT}/benchmarks/optimize/{{shape}}.tsv"
    conda:
        ENV
    shell:
        # --resume continues a checkpoint an interrupted job left; --restart-other starts over
        # when inputs or options changed since (Snakemake reruns the job then).
        "layoutopt optimize --mesh {input.mesh:q} --layout {input.layout:q} --out {params.folder:q}"
        " {params.args:q} --threads {threads} --resume --restart-other --quiet 2> {log:q}"


rule check:
    # The counts and the start's energy for the summary, from the start optimize used (the
    # projection, or its repair: done once, by optimize). Printed straight into the output:
    # Snakemake removes the output of a failed or terminated job (a temporary file beside it
    # would stay), and --rerun-incomplete redoes a job a killed Snakemake left.
    input:
        mesh=shape_file("mesh.obj"),
        start=shape_file("optimized/initial.json"),
    output:
        f"{OUT}/{{shape}}/check.json",
    log:
        f"{OUT}/{{shape}}/logs/check.log",
    benchmark:
        f"{OUT}/benchmarks/check/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt check --mesh {input.mesh:q} --layout {input.start:q} --threads {threads}"
        " --json > {output:q} 2> {log:q}"
