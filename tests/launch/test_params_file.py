"""The `--processes` parameter file: what a node process reads from it is what the scenario
says, type included."""
from __future__ import annotations

from dataclasses import replace

import pytest

from metro_ato.launch.processes import write_params_file
from metro_ato.launch.scenario import Scenario
from tests.conftest import release_domain_id, reserve_test_domain

pytestmark = pytest.mark.dds  # the node starts a participant


@pytest.mark.parametrize("run_id", ["95750565239581e5", "1234567890123456", "0a04007f33ed1a0c"])
def test_a_run_id_that_looks_like_a_number_stays_a_string(tmp_path, run_id):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    params = write_params_file(replace(Scenario(), run_id=run_id), None,
                               tmp_path / "params.yaml")
    context, domain = Context(), reserve_test_domain()
    # the ROS parser itself (rcl), as a node process started with --params-file reads it
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(params)],
               domain_id=domain)
    try:
        node = Node("train_plant", context=context, start_parameter_services=False)
        try:
            assert node.declare_parameter("run_id", "").value == run_id
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        release_domain_id(domain)
