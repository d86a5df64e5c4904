"""Studies at scale (docs/SWEEPS.md): a spec of what varies and what runs (plan, track or
both) expands to points; an engine (a local process pool, or Dask) runs them; each row is
stored as it finishes, so a killed study resumes where it stopped."""
