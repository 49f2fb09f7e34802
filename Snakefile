# layoutopt pipeline: isotropic remeshing -> layout initialization -> (multi-resolution) embedding
# optimization -> integer-grid quad extraction, with the Laplacian-smoothed, unoptimized and
# QuadriFlow baselines at the same resolution -> evaluation -> co-segmentation transfer between
# the configured pairs of shapes -> figures and report. The rules live in rules/, one file per
# stage; rules/common.smk reads the configuration (once) and builds each command's arguments.
#
# Every rule reads and writes only its declared files, so the same Snakefile scales out through
# Snakemake's executors (profiles/ has a cluster example). Threads are Snakemake's default (1);
# memory and time requests are in profiles/default/config.yaml, which Snakemake reads by itself.
# No rule lets a shell interpret a configured string: every value reaches the command quoted.
#
#   snakemake --cores 2                       # config/default.yaml: built-in shapes
#   snakemake --cores 2 --configfile my.yaml  # your meshes (replaces the default config)
#   snakemake --report results/report.html    # the HTML report of the last run

import sys

from snakemake.utils import min_version

min_version("8.0")


if not workflow.config_settings.configfiles:

    configfile: "config/default.yaml"


include: "rules/common.smk"


# the landing page of `snakemake --report`: what ran and the main tables (report rule's landing.html)
report: "report/workflow.rst"


wildcard_constraints:
    shape="[A-Za-z0-9_-]+",
    pair="[A-Za-z0-9_-]+",
    collection="[A-Za-z0-9_-]+",
    method="|".join(METHODS),


rule all:
    input:
        f"{OUT}/summary.json",
        f"{OUT}/report.md",
        expand(f"{OUT}/{{shape}}/initial.png", shape=SHAPES),
        expand(f"{OUT}/{{shape}}/figures/quality.png", shape=SHAPES),
        expand(f"{OUT}/pairs/{{pair}}/segmentation.png", pair=PAIRS),
        expand(f"{OUT}/collections/{{collection}}/summary.json", collection=COLLECTIONS),
        # the per-method metrics are targets too: deleting one reruns it and the report only
        shape_outputs(f"{OUT}/{{shape}}/evaluate/{{method}}.json"),


onerror:
    # with --keep-going the other shapes ran to the end: name each one that did not, and why
    from pipeline.failures import unfinished_shapes

    for name, why in unfinished_shapes(OUT, SHAPES).items():
        print(f"shape {name} failed: {why}", file=sys.stderr)


include: "rules/layout.smk"
include: "rules/optimize.smk"
include: "rules/quads.smk"
include: "rules/evaluate.smk"
include: "rules/correspond.smk"
include: "rules/report.smk"
