"""The core never imports rclpy or message packages: import every core module with them blocked."""
import subprocess
import sys

from tests.conftest import REPO

BLOCKER = r"""
import importlib, importlib.abc, pkgutil, sys
BLOCKED = ("rclpy", "std_msgs", "rosgraph_msgs", "builtin_interfaces", "rosidl_runtime_py")
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked import of {name}")
        return None
sys.meta_path.insert(0, Block())
import metro_ato
skip = ("nodes", "ros", "graph", "launch")
names = []
for info in pkgutil.walk_packages(metro_ato.__path__, "metro_ato."):
    parts = info.name.split(".")
    if any(p.startswith(skip) for p in parts[1:]) or parts[-1] == "__main__":
        continue
    importlib.import_module(info.name)
    names.append(info.name)
print(len(names), " ".join(names))
"""


def test_every_core_module_imports_with_rclpy_blocked():
    out = subprocess.run([sys.executable, "-c", BLOCKER], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    count, names = out.stdout.split(" ", 1)
    for expected in ("metro_ato.model.dynamics", "metro_ato.safety.limits", "metro_ato.sim.modes",
                     "metro_ato.metrics", "metro_ato.io.ttobench"):
        assert expected in names.split()
    assert int(count) >= 15


def test_blocker_really_blocks():
    code = BLOCKER.split("import metro_ato")[0] + "import rclpy\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "blocked import of rclpy" in out.stderr
