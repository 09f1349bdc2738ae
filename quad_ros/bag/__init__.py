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

"""rosbag2 bags (version 9, MCAP storage) without a ROS install: write, read, repair.

:mod:`.writer` records, :mod:`.reader` reads back, :mod:`.repair` rebuilds a
bag cut short, :mod:`.format` holds what a Jazzy bag is made of. The names of
the files a bag folder may hold besides the bag are here: the standard library
is enough to know them.
"""

#: The suffix given to the original file when a repaired copy takes its name.
BROKEN_SUFFIX = ".broken"
#: The file :class:`quad_ros.bag.writer.BagWriter` keeps free space in while it records.
RESERVE_NAME = ".bag_reserve"
