"""The launcher behind `scripts/run_ato.py`: one process or one process per node."""
