"""sph_fast: numba twins of sph_ref's hot functions (same signatures, same numbers)."""
