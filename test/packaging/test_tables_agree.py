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

"""The package's tables agree with what they describe.

Most facts are derived from one place (a sensor's specification, the node
registry, the table of control laws, the parameter file). Where two places
must still name the same things (a topic the metrics reader decodes, a key a
specification reads, a type a codec encodes), this says they do.
"""

from __future__ import annotations

import pytest

from quad_ros.core import sensors
from quad_ros.core.control import LAWS
from quad_ros.core.control.config import FEEDBACK_CHOICES
from quad_ros.core.estimation.gates import GATE_PREFIX
from quad_ros.core.params.files import config_path, load_parameter_file, node_parameters
from quad_ros.core.sensors.faults import FAULT_KINDS, PREFIX
from quad_ros.nodes.controller import feedback_topics
from quad_ros.ros import codecs, registry
from quad_ros.ros.qos import QOS
from quad_ros.run import recorded

DEFAULT = load_parameter_file(config_path("default"))
SPECS = sensors.specs()


def test_the_catalog_is_the_sensors_modules():
    assert tuple(spec.name for spec in SPECS) == sensors.NAMES
    assert len(set(spec.topic for spec in SPECS)) == len(SPECS)


@pytest.mark.parametrize("spec", SPECS, ids=lambda spec: spec.name)
def test_a_sensors_message_has_a_codec_with_the_fields_its_spec_fills(spec):
    record = codecs.CODECS[spec.message].record
    assert set(spec.fields) <= set(record._fields), set(spec.fields) - set(record._fields)
    assert set(spec.fields.values()) == set(spec.sample.__slots__)
    assert set(spec.inputs) <= set(registry.TRUTH_INPUTS)


@pytest.mark.parametrize("spec", SPECS, ids=lambda spec: spec.name)
def test_a_sensors_parameters_are_in_the_default_profile(spec):
    values = node_parameters(DEFAULT, spec.name)
    assert f"/**/{spec.name}" in DEFAULT
    assert f"{spec.name}_rate_hz" in DEFAULT["/**"]  # shared: the estimator schedules on it
    for kind in FAULT_KINDS:
        assert f"{PREFIX}{kind}_s" in values
    for field in spec.fault_fields:
        assert f"{PREFIX}{field.bias_key}" in values and f"{PREFIX}{field.outlier_key}" in values
    spec.params.from_params(values)  # and they build


@pytest.mark.parametrize("spec", SPECS, ids=lambda spec: spec.name)
def test_a_sensors_channels_have_their_gate_and_switch_in_the_estimator(spec):
    estimator = DEFAULT["/**/estimator"]
    for channel in spec.channels:
        assert GATE_PREFIX + channel.gate_key in estimator, channel.name
        if channel.enabled_by is not None:
            assert isinstance(estimator[channel.enabled_by], bool), channel.enabled_by
    names = [channel.name for s in SPECS for channel in s.channels]
    assert len(set(names)) == len(names)  # each channel counts on its own


def test_every_stream_of_the_registry_has_a_codec():
    for role, entry in registry.NODES.items():
        for endpoint in (*entry.publishes, *entry.subscribes):
            assert endpoint.qos in QOS, (role, endpoint)
            if endpoint.qos == "stream":
                assert endpoint.type_name in codecs.CODECS, (role, endpoint)


def test_the_registry_lists_each_sensor_with_its_specs_topic():
    for spec in SPECS:
        entry = registry.NODES[spec.name]
        assert [(e.topic, e.type_name) for e in entry.publishes] == [(spec.topic, spec.message)]
        estimator = {e.topic: e.type_name for e in registry.NODES["estimator"].subscribes}
        assert estimator[spec.topic] == spec.message


def test_the_topics_the_metrics_reader_decodes_are_published_with_those_types():
    published = {e.topic: e.type_name for entry in registry.NODES.values()
                 for e in entry.publishes}
    assert published[recorded.TRUTH] == registry.ODOMETRY
    assert published[recorded.ESTIMATE] == registry.ODOMETRY
    assert published[recorded.COMMAND] == registry.JOINT_STATE
    assert published[recorded.REFERENCE] == codecs.REFERENCE.type_name
    assert published[recorded.WIND] == codecs.VECTOR3.type_name
    assert published[recorded.TOUCHDOWN] == codecs.VECTOR3.type_name


def test_every_feedback_but_open_loop_has_its_odometry_subscription():
    assert set(feedback_topics()) == set(FEEDBACK_CHOICES) - {"open_loop"}


def test_the_shipped_law_is_in_the_table_of_laws():
    assert DEFAULT["/**/controller"]["law"] in LAWS
    assert all(name == law.name for name, law in LAWS.items())


def test_the_console_scripts_are_the_registrys_executables():
    scripts = dict(line.replace(" ", "").split("=") for line in registry.console_scripts())
    assert scripts.pop("quad-ros") == "quad_ros.cli:main"
    assert scripts == {entry.executable: entry.entry_point for entry in registry.NODES.values()}


def test_the_role_lists_are_the_registrys_order():
    assert registry.VEHICLE_ROLES == tuple(
        role for role, entry in registry.NODES.items() if entry.per_vehicle)
    assert registry.REPLACEABLE_ROLES == tuple(r for r in registry.VEHICLE_ROLES if r != "plant")
