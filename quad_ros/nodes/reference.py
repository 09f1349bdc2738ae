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

"""The reference generator: the setpoint at every tick and the whole planned path.

Publishes ``reference`` (``trajectory_msgs/MultiDOFJointTrajectory``, one point:
position and yaw, velocity and acceleration feed-forward, world frame) stamped
with each ``/clock`` tick, and ``path`` (``nav_msgs/Path``, transient local) once.
Each tick once, in order: a ``/clock`` stamped for another tick (or not from
the graph's clock) moves nothing; a tick offered again gets the same
setpoint again.
"""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Path

from quad_ros.ros import conversions, codecs
from quad_ros.core.trajectory import Trajectory, trajectory_from_params
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.ros.qos import LATCHED_QOS

#: Spacing of the published planned path, s.
PATH_STEP_S = 0.5


class ReferenceNode(QuadNode):
    """Samples the configured trajectory (mission, hover or circle) at each tick."""

    ROLE = "reference"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.publisher = self.advertise("reference")
        self.path_publisher = self.create_publisher(Path, "path", LATCHED_QOS)
        self.inbox = self.make_inbox(("clock",))
        self.listen("/clock", self._on_clock)
        self._publish_path()
        trajectory = self.config
        self.get_logger().info(
            f"{self.values['trajectory']} trajectory, {trajectory.duration_s:.2f} s, "
            f"{len(trajectory.waypoints)} waypoints")

    def build(self, values: dict[str, Any]) -> Trajectory:
        return trajectory_from_params(values)

    def apply(self, config: Trajectory) -> None:
        self.config = config
        self._publish_path()

    def _publish_path(self) -> None:
        self.path_publisher.publish(conversions.path_message(self.config.path(PATH_STEP_S), 0))

    def _on_clock(self, msg: codecs.ClockRecord) -> None:
        if not self.new_input(self.inbox, "clock", msg, self.publisher):
            return
        while (stamp_ns := self.inbox.ready(("clock",))) is not None:
            self.inbox.take("clock", stamp_ns)
            self.follow_stamp(stamp_ns)
            record = conversions.reference_message(self.config.sample(stamp_ns * 1e-9), stamp_ns)
            self.inbox.finish(stamp_ns, record)
            self.publisher.publish(record)


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros reference``."""
    return run_node(ReferenceNode, ReferenceNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
