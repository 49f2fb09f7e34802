# Stage 6: the summary over all shapes and the tables of results/report.md.


rule summary:
    input:
        checks=expand(f"{OUT}/{{shape}}/check.json", shape=SHAPES),
        histories=expand(f"{OUT}/{{shape}}/optimized/history.json", shape=SHAPES),
    output:
        f"{OUT}/summary.json",
    params:
        shapes=list(SHAPES),
    log:
        f"{OUT}/logs/summary.log",
    benchmark:
        f"{OUT}/benchmarks/summary/all.tsv"
    conda:
        ENV
    shell:
        "python -m pipeline.summarize --shapes {params.shapes:q} --checks {input.checks:q}"
        " --histories {input.histories:q} --out {output:q} > {log:q} 2>&1"


rule report:
    input:
        summary=f"{OUT}/summary.json",
        evaluations=shape_outputs(f"{OUT}/{{shape}}/evaluate/{{method}}.json"),
        histories=expand(f"{OUT}/{{shape}}/optimized/history.json", shape=SHAPES),
        pairs=expand(f"{OUT}/pairs/{{pair}}/summary.json", pair=PAIRS),
        collections=expand(
            f"{OUT}/collections/{{collection}}/summary.json", collection=COLLECTIONS
        ),
        # not read: every other job runs first, so that the runtime table has all their records
        pictures=expand(
            [f"{OUT}/{{shape}}/initial.png", f"{OUT}/{{shape}}/figures/quality.png"],
            shape=SHAPES,
        ),
    output:
        markdown=f"{OUT}/report.md",
        # report/workflow.rst includes it: the landing page's "what ran" and tables
        landing=f"{OUT}/report/landing.html",
        quality=report(
            f"{OUT}/report/quality.html",
            category=report_category["tables"],
            caption="../report/quality_table.rst",
        ),
        runtime=report(
            f"{OUT}/report/runtime.html",
            category=report_category["tables"],
            caption="../report/runtime.rst",
        ),
        pairs=report(
            f"{OUT}/report/pairs.html",
            category=report_category["tables"],
            caption="../report/pairs.rst",
        ),
    params:
        shapes=list(SHAPES),
        pairs=lambda wildcards, input: [w for f in input.pairs for w in ("--pairs", f)],
        collections=lambda wildcards, input: [
            w for f in input.collections for w in ("--collections", f)
        ],
        # shapes_from files left out at parse time, as NAME=REASON words
        failed=[w for name, why in PLAN.failed.items() for w in ("--failed", f"{name}={why}")],
        benchmarks=f"{OUT}/benchmarks",
        run=run_spec,
        html_dir=lambda wildcards, output: str(Path(output.landing).parent),
    log:
        f"{OUT}/logs/report.log",
    benchmark:
        f"{OUT}/benchmarks/report/all.tsv"
    conda:
        ENV
    shell:
        "python -m pipeline.report --shapes {params.shapes:q} --summary {input.summary:q}"
        " --evaluations {input.evaluations:q} --histories {input.histories:q} {params.pairs:q}"
        " {params.collections:q} {params.failed:q} --benchmarks {params.benchmarks:q} --run {params.run:q}"
        " --out {output.markdown:q} --html-dir {params.html_dir:q} > {log:q} 2>&1"
