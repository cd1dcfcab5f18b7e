"""Studies composed from the parts: reproductions, tables, sweeps, limits."""
