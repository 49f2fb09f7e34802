# The software every pipeline rule uses: this repository's package and its pinned dependencies.
# Used by `snakemake --use-conda` (e.g. on a cluster without a prepared Python); on a machine where
# the README's install command ran, the rules use the active environment instead.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -c ../requirements/constraints.txt
      - -e ..
