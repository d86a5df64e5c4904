"""File formats at the edge: project YAML and TTOBench JSON, converted to SI once."""
from metro_ato.io.loading import DEFAULT_LINE, DEFAULT_TRAIN, load_interval, load_line, load_train

__all__ = ["DEFAULT_LINE", "DEFAULT_TRAIN", "load_interval", "load_line", "load_train"]
