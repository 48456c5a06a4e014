"""Studies over many forward runs: grids, the bend map, sweeps (locally or on Dask).
Imports forward, model and engine."""
