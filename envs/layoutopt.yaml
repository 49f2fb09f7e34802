# The software of the pipeline: this repository's package with its `pipeline` extra (Snakemake,
# the configuration's readers: every job re-reads the Snakefile) and its pinned dependencies.
# The Snakefile's global `conda:` uses it with `snakemake --use-conda` (e.g. on a cluster without
# a prepared Python); on a machine where the README's install command ran, the rules use the
# active environment instead.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -c ../requirements/constraints.txt
      - -e "..[pipeline]"
