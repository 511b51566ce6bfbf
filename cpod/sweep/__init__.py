"""Sweeps: a config's strides or runs computed in chunks by a pool of workers into
strides.parquet and strides.csv (docs/sweep.md names the modules after its stages)."""
