# Copyright 2026 The quad_ros authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The SE(3) law (``controller.law: se3``) in the controller node: chosen at start,
its gains tunable at run time, and its commands those of the core's law built
from the same parameters (the law itself: ``core/test_se3.py``)."""

from __future__ import annotations

from rclpy.parameter import Parameter

from quad_ros.core.control.config import controller_config
from quad_ros.core.control.se3 import Se3Law
from quad_ros.core.params.files import load_profile
from quad_ros.core.trajectory import Setpoint
from quad_ros.nodes.controller import ControllerNode

GAIN_NAMES = ("kp_position", "kd_position", "kp_attitude", "kd_attitude")


def test_the_controller_node_flies_se3_when_told_at_start(context):
    core = controller_config({**load_profile("default", "controller"), "law": "se3"}).law
    node = ControllerNode(context=context, namespace="se3_probe",
                          parameter_overrides=[Parameter("law", value="se3")])
    try:
        built = node.config.law.law
        assert isinstance(built, Se3Law) and built.name == "se3"
        assert {name: getattr(built, name) for name in GAIN_NAMES} == {
            name: getattr(core.law, name) for name in GAIN_NAMES}
        assert node.get_parameter("law").value == "se3"
        # Its gains are the ones applied at run time; the LQR's are not read.
        describe = node.describe_parameters(["se3.kp_attitude", "q_diag"])
        assert not describe[0].read_only and describe[1].read_only
        assert describe[0].additional_constraints == "3 numbers, each >= 0"
        # The node's own law answers as the core one does: 10 cm low, rolled 0.01 rad.
        state = [0.0, 0.0, 4.9, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
        setpoint = Setpoint((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
        assert node.config.law.track(state, setpoint) == core.track(state, setpoint)
    finally:
        node.destroy_node()
