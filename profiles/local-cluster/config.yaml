# `snakemake --profile profiles/local-cluster`: every job goes through a submit command, as on a
# cluster (snakemake-executor-plugin-cluster-generic), but runs on this machine. Proves that the
# rules share no state outside their declared files.
executor: cluster-generic
cluster-generic-submit-cmd: profiles/local-cluster/submit.sh
jobs: 2
latency-wait: 30
seconds-between-status-checks: 1
max-status-checks-per-second: 10
# Every job's request (mem_mb; runtime in minutes), the same in every profile of profiles/:
# most jobs fit the defaults; set-resources names the ones that need less or longer.
default-resources:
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
