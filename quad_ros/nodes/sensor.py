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

"""The sensor nodes: one node per sensor of :mod:`quad_ros.core.sensors`, ``gps``, ``imu``, …

Each samples the ground truth at its own rate (the shared ``<sensor>_rate_hz``)
with its own noise and its own seeded random stream, and stamps the
measurement with the sim time of the truth it measured. It acts on each tick
once, in order, on the graph's own truth only; the truth of a tick offered
again gets the same measurement again (:mod:`quad_ros.nodes.lockstep`). The
faults of its ``faults.*`` parameters (:mod:`quad_ros.core.sensors.faults`)
act on what it sends; in an outage it still answers each tick it is due at,
with a message flagged invalid. What it subscribes to, publishes and measures
is its specification's (:class:`~quad_ros.core.sensors.spec.SensorSpec`): the
node is the same for all.
"""

from __future__ import annotations

from functools import cache
from types import SimpleNamespace
from typing import Any, Callable

from quad_ros.core import sensors
from quad_ros.core.params.getters import get_int
from quad_ros.core.sensors.config import SensorConfig, sensor_config
from quad_ros.core.sensors.spec import Truth
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.ros import conversions
from quad_ros.ros.registry import TRUTH_INPUTS


class SensorNode(QuadNode):
    """A sensor of the catalog behind its faults, fed by the truth of each tick.

    Parameters
    ----------
    sensor : str
        Its name (one of :data:`quad_ros.core.sensors.NAMES`): the node's name,
        YAML section and registry entry. :func:`sensor_node` gives the class of
        one sensor, which needs none.
    """

    def __init__(self, *, sensor: str | None = None, **kwargs: Any) -> None:
        if sensor is not None:
            self.ROLE = sensor
        self.spec = sensors.spec_of(self.ROLE)
        super().__init__(**kwargs)
        self.sensor = self.config.make_sensor(get_int(self.values, "run_seed", minimum=0))
        self.gravity_mps2 = VehicleParams.from_params(self.values).gravity_mps2
        self.inputs = {name: TRUTH_INPUTS[name][0] for name in self.spec.inputs}
        self.inbox = self.make_inbox(self.inputs)
        self.publisher = self.advertise(self.spec.topic)
        for name, topic in self.inputs.items():
            self.listen(topic, lambda m, n=name: self._on_input(n, m))
        self.get_logger().info(f"{self.config.params}; {self.config.faults.describe()}")

    def build(self, values: dict[str, Any]) -> SensorConfig:
        get_int(values, "run_seed", minimum=0)
        return sensor_config(self.ROLE, values)

    def apply(self, config: SensorConfig) -> None:
        # New noise, rate or faults from the next sample on; the random streams
        # carry on, and so does the sample a stuck sensor holds.
        self.config = config
        self.sensor = self.sensor.reconfigured(config.spec.model(config.params, self.sensor.rng),
                                               config.faults)
        self.sensor.schedule.reset(self.inbox.done_ns * 1e-9 + 1e-9)
        self.get_logger().info(config.faults.describe())

    def _on_input(self, name: str, msg: Any) -> None:
        if not self.new_input(self.inbox, name, msg, self.publisher):
            return
        # The tick due, once all its inputs are in; then any held for the next one.
        while (stamp_ns := self.inbox.ready(self.inputs)) is not None:
            self._measure(stamp_ns)

    def _measure(self, stamp_ns: int) -> None:
        self.follow_stamp(stamp_ns)
        inputs = {n: self.inbox.take(n, stamp_ns) for n in self.inputs}
        record = None
        if self.sensor.due(stamp_ns * 1e-9) and None not in inputs.values():
            # (An input lost on the way, real time only: no sample for the tick.)
            accel = inputs.get("accel")
            truth = Truth(conversions.state_from_odometry(inputs["odom"]),
                          accel.linear if accel is not None else (0.0, 0.0, 0.0),
                          self.gravity_mps2)
            record = conversions.sensor_message(self.spec, self.sensor.measure(truth), stamp_ns)
        self.inbox.finish(stamp_ns, record)
        if record is not None:
            self.publisher.publish(record)


@cache
def sensor_node(sensor: str) -> type[SensorNode]:
    """The node class of one sensor (``sensor_node("gps")(context=…)``)."""
    spec = sensors.spec_of(sensor)
    return type(f"{sensor.capitalize()}Node", (SensorNode,),
                {"ROLE": sensor, "__doc__": f"The {sensor} node: {spec.summary}."})


def main_of(sensor: str) -> Callable[[list[str] | None], int]:
    """The executable of one sensor: ``ros2 run quad_ros <sensor>``."""
    def main(args: list[str] | None = None) -> int:
        return run_node(sensor_node(sensor), sensor, args)

    main.__name__ = main.__qualname__ = f"{sensor}_main"
    return main


#: Each sensor's executable, ``mains.<sensor>`` (the registry's entry points).
mains = SimpleNamespace(**{name: main_of(name) for name in sensors.NAMES})
