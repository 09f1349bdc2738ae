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

"""The middleware settings every process of the graph starts with.

Fast DDS finds a participant that missed another's first announcements only at
that one's next periodic announcement, 3 s apart by default: nodes started
one after another found each other up to 3 s late. The shipped profile
``config/fastdds_discovery.xml`` announces more often at first and then every
second (see its comment for the figures). It is the default profile of the
processes quad_ros starts (nodes, bringup, tools) unless the user names a
profile file of their own, or runs another middleware. Standard library only.
"""

from __future__ import annotations

import os

from quad_ros.core.params.files import config_path

#: The variables Fast DDS reads its XML profile file from.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: The shipped profile, in ``config/``.
DISCOVERY_PROFILE = "fastdds_discovery.xml"


#: Seconds between two looks at the graph while waiting for a topic.
POLL_S = 0.05
#: Seconds the graph must stay unchanged before discovery counts as settled.
#: Participants that answer a newcomer at once are found within a few tenths
#: of a second of each other; one that misses that exchange is found only at
#: its next periodic announcement, seconds later (``--settle`` is for graphs
#: of many processes).
SETTLE_S = 1.0
#: Seconds a topic's publishers must stay the same before ``echo`` picks its
#: QoS from them (the endpoints of one process are discovered together).
PUBLISHERS_SETTLE_S = 0.5
#: Default upper bound, in seconds, of the wait for discovery to settle.
DISCOVERY_WAIT_S = 5.0


def use_discovery_profile() -> str | None:
    """Point Fast DDS at the shipped discovery profile, before the first
    participant of the process is made; children inherit it. Returns the file,
    or ``None`` when the user's settings stand (their own profile, or an
    ``RMW_IMPLEMENTATION`` other than Fast DDS)."""
    if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return None
    if any(os.environ.get(name) for name in PROFILE_VARIABLES):
        return None

    path = str(config_path(DISCOVERY_PROFILE))
    os.environ[PROFILE_VARIABLES[0]] = path
    return path
