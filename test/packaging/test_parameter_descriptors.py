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

"""Parameter descriptors as ROS sees them: fixed types, the builders' ranges, the
YAML's descriptions, read-only structure, and start values checked before use.

Each role is declared on a bare ``rclpy.node.Node`` with the real builder of
its node class; the builders are pure, so the class itself stands in for
``self``. A set goes through the builder as a node's own callback does.
"""

import math
import re
import types

import pytest
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from quad_ros.core import sensors
from quad_ros.core.params.read_only import READ_ONLY_KEYS, read_only_reason
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.files import load_profile
from quad_ros.core.params.descriptions import mentions_unit, unit_of
from quad_ros.nodes.base import check_command_line, sim_time_overrides
from quad_ros.nodes.clock import ClockNode
from quad_ros.nodes.controller import ControllerNode
from quad_ros.nodes.estimator import EstimatorNode
from quad_ros.nodes.parameters import declare_parameters
from quad_ros.nodes.plant import PlantNode
from quad_ros.nodes.reference import ReferenceNode
from quad_ros.nodes.sensor import mains, sensor_node

NODE_CLASSES = {cls.ROLE: cls for cls in (PlantNode, *map(sensor_node, sensors.NAMES),
                                          EstimatorNode, ControllerNode, ReferenceNode,
                                          ClockNode)}
ROLES = ("plant", *sensors.NAMES, "estimator", "controller", "reference")


class Probe(Node):
    """A node with the parameters of ``role``: declared, and every change built first."""

    count = 0

    def __init__(self, context, role, args=None, overrides=None, explore_writable=False):
        Probe.count += 1
        super().__init__(role, namespace=f"probe{Probe.count}", context=context,
                         cli_args=args, parameter_overrides=overrides or [])
        self.node_class = NODE_CLASSES[role]
        self.build = types.MethodType(self.node_class.build, self.node_class)
        self.values = declare_parameters(self, role, self.build,
                                         explore_writable=explore_writable)
        self.add_on_set_parameters_callback(self._check)

    def _check(self, parameters):
        candidate = {**self.values, **{p.name: p.value for p in parameters}}
        try:
            self.build(candidate)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def set(self, name, value):
        return self.set_parameters([Parameter(name, value=value)])[0]


@pytest.fixture(scope="module")
def probes(context):
    nodes = {role: Probe(context, role) for role in (*ROLES, "clock")}
    yield nodes
    for node in nodes.values():
        node.destroy_node()


def describe(node, key):
    return node.describe_parameters([key])[0]


def float_range(node, key):
    (bounds,) = describe(node, key).floating_point_range
    return bounds.from_value, bounds.to_value


# --- types --------------------------------------------------------------------------


@pytest.mark.parametrize("role", ROLES)
def test_every_default_key_is_declared_with_the_default_type(probes, role):
    node = probes[role]
    defaults = load_profile("default", role)
    assert set(defaults) - {"use_sim_time"} == set(node.values)
    for key, default in defaults.items():
        descriptor = describe(node, key)
        assert not descriptor.dynamic_typing, key
        assert descriptor.type == Parameter.Type.from_parameter_value(default).value, key


def test_an_integer_for_a_double_is_refused_by_rclpy(probes):
    node = probes["estimator"]
    result = node.set("process_sigma.position_mps", 1)
    assert not result.successful and "Wrong parameter type" in result.reason
    assert node.get_parameter("process_sigma.position_mps").value == 0.02
    assert node.set("process_sigma.position_mps", 0.05).successful
    assert node.get_parameter("process_sigma.position_mps").value == 0.05
    result = probes["controller"].set("q_diag", [1] * 12)  # an integer array for doubles
    assert not result.successful and "Wrong parameter type" in result.reason


def test_a_string_for_a_number_is_refused(probes):
    result = probes["plant"].set("vehicle.mass_kg", "heavy")
    assert not result.successful


# --- ranges: the builders' own bounds -----------------------------------------------------


@pytest.mark.parametrize("role, key, low, high", [
    ("plant", "vehicle.mass_kg", 0.0, math.inf),
    ("plant", "vehicle.linear_drag_nspm", 0.0, math.inf),
    ("plant", "vehicle.gamma_max", 0.0, math.inf),  # > gamma_min >= 0
    ("plant", "wind.gradient_t2_s", 0.0, math.inf),  # >= t1 >= t0 >= 0
    ("plant", "physics_rate_hz", 0.0, 10000.0),
    ("plant", "control_rate_hz", 0.0, 10000.0),  # <= physics_rate_hz <= 10 kHz
    ("gps", "gps_rate_hz", 0.0, 10000.0),
    ("gps", "map_datum.latitude_deg", -90.0, 90.0),
    ("estimator", "map_datum.longitude_deg", -180.0, 180.0),
    ("estimator", "process_sigma.position_mps", 0.0, math.inf),
    ("imu", "orientation_sigma_rad", 0.0, math.inf),
    ("controller", "open_loop_hover_scale", 0.0, math.inf),
    ("reference", "mission.circle_laps", 0.0, 100.0),
    ("reference", "circle.laps", 0.0, 100.0),  # a branch the mission does not take
    ("reference", "hover.duration_s", 0.0, math.inf),
])
def test_double_ranges_are_the_getters_bounds(probes, role, key, low, high):
    assert float_range(probes[role], key) == (low, high)


@pytest.mark.parametrize("role, key", [
    ("plant", "run_seed"), ("plant", "wind.seed"), ("gps", "seed"), ("imu", "seed"),
    ("gyro", "seed"), ("baro", "seed"),
])
def test_seeds_have_an_integer_range_from_zero(probes, role, key):
    (bounds,) = describe(probes[role], key).integer_range
    assert (bounds.from_value, bounds.to_value) == (0, 2 ** 63 - 1)


@pytest.mark.parametrize("role, key", [
    ("plant", "vehicle.inertia_kgm2"), ("plant", "initial_state"), ("controller", "q_diag"),
    ("reference", "offset_m"), ("plant", "model"), ("plant", "lockstep"),
    ("reference", "yaw_rad"), ("estimator", "map_datum.altitude_m"),
])
def test_lists_strings_booleans_and_unbounded_numbers_have_no_range(probes, role, key):
    descriptor = describe(probes[role], key)
    assert not descriptor.floating_point_range and not descriptor.integer_range


@pytest.mark.parametrize("role, key, text", [
    ("plant", "vehicle.mass_kg", "> 0"),
    ("plant", "vehicle.gamma_max", "> vehicle.gamma_min"),
    ("plant", "wind.gradient_t1_s", ">= wind.gradient_t0_s"),
    ("plant", "control_rate_hz", "> 0; <= physics_rate_hz"),
    ("gyro", "gyro_rate_hz", "> 0; <= control_rate_hz"),
    ("plant", "model", "one of: nonlinear, linear"),
    ("controller", "feedback", "one of: estimate, ground_truth, open_loop"),
    ("controller", "r_diag", "4 numbers, each > 0"),
    ("plant", "vehicle.inertia_kgm2", "3 numbers, each > 0"),
    ("gps", "sigma_m", "3 numbers, each >= 0"),
    ("baro", "sigma_pa", "> 0"),
    ("plant", "vehicle.linear_drag_nspm", ""),  # the range says it all
])
def test_what_a_range_cannot_say_is_in_words(probes, role, key, text):
    assert describe(probes[role], key).additional_constraints == text


def test_out_of_range_is_refused_by_rclpy_and_the_boundary_by_the_builder(probes):
    node = probes["plant"]
    result = node.set("vehicle.mass_kg", -0.1)
    assert not result.successful and "out of range" in result.reason
    result = node.set("vehicle.mass_kg", 0.0)  # inside the inclusive range, refused all the same
    assert not result.successful and result.reason == (
        "parameter 'vehicle.mass_kg' = 0.0 must be > 0.0")
    assert node.set("vehicle.mass_kg", 0.35).successful
    assert node.get_parameter("vehicle.mass_kg").value == 0.35
    result = probes["reference"].set("mission.circle_laps", 101.0)
    assert not result.successful and "out of range" in result.reason
    assert probes["reference"].set("mission.circle_laps", 2.0).successful


# --- read-only: the structure, and what a node does not apply -------------------------------


@pytest.mark.parametrize("role", ROLES)
def test_structural_keys_are_read_only_and_refuse_a_set(probes, role):
    node = probes[role]
    structural = [key for key in node.values if read_only_reason(key)]
    assert {"physics_rate_hz", "control_rate_hz", "run_seed", "initial_state",
            "scenario.duration_s"} <= set(structural)
    for key in structural:
        descriptor = describe(node, key)
        assert descriptor.read_only, key
        assert "Read-only while running: " + read_only_reason(key) in descriptor.description
        result = node.set(key, node.values[key])  # even the same value
        assert not result.successful and "read-only" in result.reason, key


@pytest.mark.parametrize("role, key", [
    ("plant", "model"), ("plant", "lockstep"), ("plant", "clock"), ("estimator", "filter"),
    ("estimator", "use_specific_force"), ("controller", "feedback"),
    ("reference", "trajectory"), ("clock", "vehicles"), ("gps", "gps_rate_hz"),
    ("plant", "scenario.name"), ("gps", "seed"), ("estimator", "initial_sigma.position_m"),
])
def test_each_structural_key_of_the_brief_is_read_only(probes, role, key):
    assert describe(probes[role], key).read_only


@pytest.mark.parametrize("role, key", [
    ("plant", "vehicle.mass_kg"), ("plant", "wind.enabled"), ("plant", "wind.seed"),
    ("plant", "realtime_factor"), ("estimator", "process_sigma.rate_radps2"),
    ("estimator", "clamp_to_ground"), ("controller", "q_diag"), ("controller", "method"),
    ("reference", "mission.circle_radius_m"), ("reference", "offset_m"), ("gps", "sigma_m"),
    ("imu", "specific_force_sigma_mps2"), ("gyro", "sigma_radps"), ("baro", "sigma_pa"),
    ("baro", "bias_pa"),
    ("controller", "poles"),  # read with method: place, and method may change
])
def test_tuning_keys_the_node_applies_stay_writable(probes, role, key):
    assert not describe(probes[role], key).read_only


def test_a_writable_choice_keeps_its_branch_writable(context):
    node = Probe(context, "controller")
    try:
        assert node.values["method"] == "lqr"
        poles = [0.9 + 0.004 * i for i in range(12)]
        assert node.set("method", "place").successful
        node.values["method"] = "place"
        assert node.set("poles", poles).successful
        result = node.set("poles", [1.5] * 12)  # outside the unit circle: the builder says so
        assert not result.successful and "poles[0]" in result.reason
    finally:
        node.destroy_node()


@pytest.mark.parametrize("role, key", [
    ("gps", "vehicle.mass_kg"),  # the GPS has no use for the vehicle
    ("imu", "vehicle.gravity_mps2"),  # read once at start, not by its builder
    ("reference", "circle.radius_m"),  # the mission is flown
    ("reference", "hover.position_m"),
    ("clock", "vehicle.mass_kg"),
])
def test_keys_a_node_does_not_apply_are_read_only_there(probes, role, key):
    descriptor = describe(probes[role], key)
    assert descriptor.read_only
    assert f"the {role} node does not apply it at run time" in descriptor.description


@pytest.mark.parametrize("role", (*ROLES, "clock"))
def test_exploring_the_writable_choices_changes_no_read_only_flag(context, probes, role):
    # The quick declaration keeps the unread keys of a node with a writable
    # choice writable; running every branch must find none of them unused.
    full = Probe(context, role, explore_writable=True)
    try:
        for key in full.values:
            assert describe(full, key).read_only == describe(probes[role], key).read_only, key
        if role == "controller":  # method: place, a writable branch, reads the poles
            assert describe(full, "poles").additional_constraints == "12 numbers"
    finally:
        full.destroy_node()


def test_every_read_only_pattern_matches_a_default_key():
    keys = {key for role in (*ROLES, "clock") for key in load_profile("default", role)}
    for pattern, _ in READ_ONLY_KEYS:
        assert any(re.fullmatch(pattern.replace(".", r"\.").replace("*", ".*"), key)
                   for key in keys), pattern


# --- descriptions ---------------------------------------------------------------------------


@pytest.mark.parametrize("role", ROLES)
def test_descriptions_stand_alone_with_their_unit(probes, role):
    node = probes[role]
    for key in node.values:
        description = describe(node, key).description
        assert len(description.split()) >= 3 and "config/default.yaml" not in description, key
        unit = unit_of(key)
        if unit:
            assert mentions_unit(description, unit), f"{key}: {description}"


@pytest.mark.parametrize("role, key, start", [
    ("plant", "vehicle.mass_kg", "Vehicle mass m, kg."),
    ("plant", "physics_rate_hz", "Plant integration rate: physics steps per second"),
    ("gps", "seed", "Seed of the GPS noise stream"),  # the gps section's, not the imu's
    ("imu", "seed", "Seed of the IMU noise stream"),
    ("baro", "seed", "Seed of the barometer noise stream"),
    ("plant", "wind.seed", "Seed of the wind's random stream"),
    ("estimator", "process_sigma.position_mps", "Process noise on the position, m/s/sqrt(Hz)"),
])
def test_descriptions_are_the_yaml_comments(probes, role, key, start):
    assert describe(probes[role], key).description.startswith(start)


# --- start values: overrides, checked before anything is declared ----------------------------


def test_params_file_overrides_are_declared_and_returned(context, tmp_path):
    path = tmp_path / "overrides.yaml"
    path.write_text("/**:\n  ros__parameters:\n    vehicle:\n      mass_kg: 0.25\n"
                    "      arm_length_m: 1\n"  # an integer for a double: taken as 1.0
                    "/**/plant:\n  ros__parameters:\n    wind:\n      constant_mps: [1, 0, 0]\n"
                    "    model: linear\n")
    node = Probe(context, "plant", args=["--ros-args", "--params-file", str(path)])
    try:
        assert node.values["vehicle.mass_kg"] == 0.25
        assert node.values["vehicle.arm_length_m"] == 1.0
        assert type(node.values["vehicle.arm_length_m"]) is float
        assert node.values["wind.constant_mps"] == [1.0, 0.0, 0.0]
        assert node.get_parameter("model").value == "linear"
        assert node.get_parameter_types(["vehicle.arm_length_m"]) == [Parameter.Type.DOUBLE.value]
        assert node.get_parameter("vehicle.gravity_mps2").value == 9.8  # default kept
    finally:
        node.destroy_node()


def test_use_sim_time_is_left_to_rclpy(probes):
    node = probes["plant"]
    assert "use_sim_time" not in node.values and node.has_parameter("use_sim_time")


@pytest.mark.parametrize("override, message", [
    (Parameter("vehicle.mass_kg", value="heavy"),
     "parameter 'vehicle.mass_kg' must be a number, got 'heavy'"),
    (Parameter("physics_rate_hz", value=20000.0),
     "parameter 'physics_rate_hz' = 20000.0 must be <= 10000.0: the plant integrates"),
    (Parameter("gps_rate_hz", value=200.0), "parameter 'gps_rate_hz' = 200.0 must be <= 100.0"),
    (Parameter("vehicle.mass_kg", value=-1.0), "parameter 'vehicle.mass_kg' = -1.0 must be > 0.0"),
    (Parameter("model", value="quantum"), "parameter 'model' = 'quantum' must be one of"),
    (Parameter("run_seed", value=-1), "parameter 'run_seed' = -1 must be >= 0"),
])
def test_bad_start_values_stop_the_node_with_one_line(context, override, message):
    with pytest.raises(ParameterError) as caught:
        Probe(context, "plant", overrides=[override])
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_an_unknown_key_on_the_command_line_names_the_closest_known_one(tmp_path):
    with pytest.raises(ParameterError, match=r"did you mean 'vehicle\.mass_kg'\?"):
        check_command_line("gps", ["gps", "--ros-args", "-p", "vehicle.mass_kgg:=0.3"])
    with pytest.raises(ParameterError, match=r"did you mean 'sigma_m'\?"):
        check_command_line("gps", ["gps", "--ros-args", "-p", "sigma_mm:=[1.0]"])
    path = tmp_path / "typo.yaml"
    path.write_text("/**:\n  ros__parameters:\n    vehicle:\n      mass_kgg: 0.3\n")
    with pytest.raises(ParameterError, match=r"'vehicle\.mass_kgg' in /\*\* of .*typo\.yaml: "
                                             r"did you mean 'vehicle\.mass_kg'\?"):
        check_command_line("gps", ["gps", "--ros-args", "--params-file", str(path)])
    # Known keys, of this node or another (a /** file reaches every node), and rclpy's.
    check_command_line("gps", ["gps", "--ros-args", "-p", "sigma_m:=[1.0,1.0,1.0]",
                               "-p", "model:=linear", "-p", "use_sim_time:=true"])


def test_use_sim_time_false_is_refused_with_one_line_not_overridden(tmp_path, capsys):
    """A quad_ros node runs on the sim time of the plant's ticks: asking for the wall
    clock is refused, on the command line, in a parameter file and from Python."""
    with pytest.raises(ParameterError, match="use_sim_time is false"):
        check_command_line("gps", ["gps", "--ros-args", "-p", "use_sim_time:=false"])
    path = tmp_path / "wall.yaml"
    path.write_text("/**/gps:\n  ros__parameters:\n    use_sim_time: false\n")
    with pytest.raises(ParameterError, match=r"wall\.yaml: use_sim_time is false"):
        check_command_line("gps", ["gps", "--ros-args", "--params-file", str(path)])
    check_command_line("imu", ["imu", "--ros-args", "--params-file", str(path)])  # not its own
    with pytest.raises(ParameterError, match="use_sim_time is false"):
        sim_time_overrides({"parameter_overrides": [Parameter("use_sim_time", value=False)]})
    assert mains.gps(["gps", "--ros-args", "-p", "use_sim_time:=False"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gps: error: use_sim_time is false"), err


def test_a_key_the_node_does_not_read_is_still_range_checked_at_start(context):
    # circle.* is not read while the mission is flown, but its range holds.
    with pytest.raises(ParameterError, match=r"'circle\.laps' = 500\.0 must be <= 100\.0"):
        Probe(context, "reference", overrides=[Parameter("circle.laps", value=500.0)])


def test_another_nodes_key_is_ignored_as_ros_does(context):
    node = Probe(context, "gps", overrides=[Parameter("model", value="linear")])
    try:
        assert not node.has_parameter("model")
    finally:
        node.destroy_node()
