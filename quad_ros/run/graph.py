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

"""Bringup: start every node of a scenario, run it to the end, shut down cleanly.

Launch is not available from PyPI, so this is plain Python. One process holds
every node by default; with ``processes=True`` each node is its own OS process
started with ``--ros-args --params-file``, and this process keeps the recorder
and watches the run. Either way every node reads the run's ``params.yaml``,
written first: the profile, the scenario overlay, the seed and the resolved
duration, in one file.

In one process the nodes deliver to each other through a local bus
(``transport="bus"``, :mod:`quad_ros.ros.bus`), or through the middleware
like any rclpy nodes on one executor (``transport="rclpy"``, as ros2/demos'
``composed`` example does); both give the same bag.

What a run starts and records is derived from :mod:`quad_ros.ros.registry`. Roles
left out (``without``) are expected from outside: a user's own node on the
same topics takes the place of a built-in one.

The plant is started once the graph is connected (every node's subscriptions
see their publishers); the plant's tick timeout covers any message still lost
after that. A watchdog ends a run that makes no progress for ``watchdog_s``
with the name of the node that did not answer. The phases of a run are
:mod:`quad_ros.run.phases`'s, filled in by :mod:`quad_ros.run.in_process` and
:mod:`quad_ros.run.processes`.
"""

from __future__ import annotations

from pathlib import Path

from quad_ros import signals
from quad_ros.ros.discovery import use_discovery_profile
from quad_ros.ros.domain import DomainClaim
from quad_ros.run import WATCHDOG_S
from quad_ros.run.folder import prepare_output_folder
from quad_ros.run.in_process import run_in_process
from quad_ros.run.phases import Progress, RunOutcome
from quad_ros.run.plan import RunPlan, write_parameter_file
from quad_ros.run.processes import run_processes


def run(plan: RunPlan, out: Path, *, processes: bool = False, progress: bool = True,
        transport: str = "bus", watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Claim the ROS domain, write ``params.yaml``, run the graph, and leave the bag
    in ``out/bag``.

    Raises :class:`~quad_ros.ros.domain.DomainBusy` when another run holds the domain,
    :class:`~quad_ros.run.folder.OutputFolderError` when ``out`` cannot take the
    run: both before anything is written.
    """
    use_discovery_profile()  # this process's participant and the nodes'

    # Signals are raised between two spins, never inside a callback (quad_ros.signals).
    with DomainClaim(), signals.deferred():
        prepare_output_folder(out)
        bag_path = out / "bag"
        params_file = write_parameter_file(plan, out / "params.yaml")
        shown = Progress(plan, enabled=progress)
        if processes:
            return run_processes(plan, params_file, bag_path, shown, watchdog_s=watchdog_s)
        return run_in_process(plan, params_file, bag_path, shown, transport=transport,
                              watchdog_s=watchdog_s)
