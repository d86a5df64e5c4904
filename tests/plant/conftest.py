"""The tracking tests' fixtures: the Qingdao scenario and its 153 s coast reference."""
from tests.control.conftest import reference_153, scenario  # noqa: F401 (fixtures)
