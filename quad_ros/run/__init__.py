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

"""One run: its plan (no ROS), the graph that flies it in one process or many, and its outputs.

The options every graph run takes are here, where the command line reads them
without importing anything heavy.
"""

#: Wall seconds without a new tick after which a run is ended (``--watchdog``).
WATCHDOG_S = 30.0
#: The in-process transports.
TRANSPORTS = ("bus", "rclpy")

