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

"""Control (Q3): the control laws, the landing that wraps any of them, and the gain design.

:data:`LAWS` is the table of laws, selected by the controller's read-only
``law`` parameter: each builds itself from the controller's parameters
(``from_params(vehicle, values, period_s)``) and implements
:class:`~quad_ros.core.control.law.ControlLaw`. Adding a law is one module in
this folder and its line here.
"""

from quad_ros.core.control.lqr import LqrLaw
from quad_ros.core.control.se3 import Se3Law

#: Every control law, by its ``controller.law`` name.
LAWS = {law.name: law for law in (LqrLaw, Se3Law)}
