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

"""Fixtures of the core's tests: flights of the core loop that several modules read."""

import pytest

from quad_ros.core.closed_loop import run_scenario


@pytest.fixture(scope="session")
def mission_noisy():
    """``mission_noisy`` (seed 0, default profile) flown once in the core loop for every
    module that reads it; read it, do not change it."""
    return run_scenario("mission_noisy", seed=0)
