"""Thin Snakemake-facing scripts, one per rule; each reads and writes only files."""
