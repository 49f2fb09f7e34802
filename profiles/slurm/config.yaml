# `snakemake --profile profiles/slurm` on a SLURM cluster (needs
# `pip install snakemake-executor-plugin-slurm`). Each job's threads (1) and the resources below
# (mem_mb, runtime in minutes) become its request; the results folder must be on a filesystem
# the nodes share.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
# Every job's request (mem_mb; runtime in minutes), the same in every profile of profiles/:
# most jobs fit the defaults; set-resources names the ones that need less or longer.
default-resources:
  slurm_partition: "normal"   # your site's partition
  slurm_account: "myaccount"  # your account
  mem_mb: 4000
  runtime: 20
set-resources:
  mesh: {mem_mb: 2000, runtime: 10}
  check: {mem_mb: 2000, runtime: 10}
  render_initial: {mem_mb: 2000, runtime: 10}
  optimize: {runtime: 120}
  quadriflow: {runtime: 30}
  evaluate: {runtime: 10}
  figures: {runtime: 10}
  correspond: {runtime: 60}
  summary: {mem_mb: 500, runtime: 5}
  report: {mem_mb: 500, runtime: 5}
