# `snakemake --profile profiles/slurm` on a SLURM cluster (needs
# `pip install snakemake-executor-plugin-slurm`). Each rule's `threads` and `resources`
# (mem_mb, runtime in minutes) become the job's request; the results folder must be on a
# filesystem the nodes share.
executor: slurm
jobs: 100
latency-wait: 60
retries: 1
default-resources:
  slurm_partition: "normal"   # your site's partition
  slurm_account: "myaccount"  # your account
  mem_mb: 4000
  runtime: 60
