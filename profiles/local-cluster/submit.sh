#!/usr/bin/env bash
# Submit command of the `local-cluster` profile: the pattern a SLURM/SGE site uses (a command that
# takes Snakemake's job script and prints a job id), here running the job on this machine in the
# background. Snakemake's cluster-generic executor calls it once per job.
set -euo pipefail
"$@" > /dev/null 2>&1 &
echo $!
