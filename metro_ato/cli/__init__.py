"""Command-line interface: `python -m metro_ato <command> ...`."""
