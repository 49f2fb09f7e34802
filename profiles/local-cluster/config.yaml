# `snakemake --profile profiles/local-cluster`: every job goes through a submit command, as on a
# cluster (snakemake-executor-plugin-cluster-generic), but runs on this machine. Proves that the
# rules share no state outside their declared files.
executor: cluster-generic
cluster-generic-submit-cmd: profiles/local-cluster/submit.sh
jobs: 2
latency-wait: 30
seconds-between-status-checks: 1
max-status-checks-per-second: 10
