"""Analysis of runs: tracking KPIs from a state log, and reports from MCAP recordings."""
