"""ament_python package metro_ato; also installs with plain pip into a venv."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "metro_ato"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={PACKAGE: ["data/*.yaml", "data/*.md"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/msg_config", glob("msg_config/*.yaml")),
    ],
    install_requires=["numpy", "scipy", "pyyaml", "matplotlib"],
    python_requires=">=3.11",
    zip_safe=True,
    maintainer="metro_ato developers",
    description="Automatic Train Operation for metros (Wang et al., Energies 2020, 13, 6093)",
    license="BSD-2-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "metro_ato = metro_ato.cli.main:main",
            "line_data_server = metro_ato.nodes.line_server:main",
            "profile_planner = metro_ato.nodes.planner_node:main",
            "tracking_controller = metro_ato.nodes.controller_node:main",
            "train_plant = metro_ato.nodes.plant_node:main",
            "recorder = metro_ato.nodes.recorder:main",
            "run_ato = metro_ato.launch.run:main",
            "replay = metro_ato.launch.replay:main",
        ],
    },
)
