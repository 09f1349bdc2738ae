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

"""The middleware profile the graph's processes start with (quad_ros/dds.py)."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

from quad_ros.ros import discovery as dds

from helpers import subprocess_env
NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


@pytest.fixture
def clean(monkeypatch):
    for name in (*dds.PROFILE_VARIABLES, "RMW_IMPLEMENTATION"):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_the_shipped_profile_is_the_default_and_announces_often(clean):
    path = dds.use_discovery_profile()
    assert path is not None and Path(path).is_file()
    assert dds.os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == path
    participant = ElementTree.parse(path).getroot().find("f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    discovery = participant.find("f:rtps/f:builtin/f:discovery_config", NS)
    assert int(discovery.findtext("f:initialAnnouncements/f:count", namespaces=NS)) == 10
    assert int(discovery.findtext("f:initialAnnouncements/f:period/f:nanosec",
                                  namespaces=NS)) == 50_000_000
    assert int(discovery.findtext("f:leaseAnnouncement/f:sec", namespaces=NS)) == 1


@pytest.mark.parametrize("variable", dds.PROFILE_VARIABLES)
def test_a_profile_of_the_users_stands(clean, variable):
    clean.setenv(variable, "/etc/my_profile.xml")
    assert dds.use_discovery_profile() is None
    assert dds.os.environ[variable] == "/etc/my_profile.xml"


def test_another_middleware_gets_no_fast_dds_profile(clean):
    clean.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    assert dds.use_discovery_profile() is None
    assert not any(dds.os.environ.get(v) for v in dds.PROFILE_VARIABLES)


def test_fast_dds_reads_the_profile(clean, tmp_path):
    # Fast DDS applies the file: a copy that turns discovery off leaves two
    # participants unable to see each other, where the shipped one finds them.
    off = tmp_path / "off.xml"
    off.write_text(Path(dds.use_discovery_profile()).read_text().replace(
        "<discovery_config>", "<discovery_config><discoveryProtocol>NONE</discoveryProtocol>"))
    code = """
import time, rclpy
from rclpy.node import Node
rclpy.init()
node = Node("announced")
other = rclpy.Context()
rclpy.init(context=other)
probe = Node("probe", context=other)
# No event announces a discovery to rclpy (Node.wait_for_node looks every 0.1 s too):
# look for the other node for up to 5 s, long enough for the shipped profile.
end = time.time() + 5
while time.time() < end and ("announced", "/") not in probe.get_node_names_and_namespaces():
    time.sleep(0.05)
print(("announced", "/") in probe.get_node_names_and_namespaces())
"""
    seen = {}
    for name, profile in (("shipped", dds.os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]),
                          ("off", str(off))):
        env = subprocess_env(FASTRTPS_DEFAULT_PROFILES_FILE=profile)
        seen[name] = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                    text=True, timeout=60).stdout.strip()
    assert seen == {"shipped": "True", "off": "False"}
