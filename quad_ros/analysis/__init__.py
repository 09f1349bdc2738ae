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

"""Offline analysis with the numerical core.

- one run's closed forms, linear models and filter costs (``analytic``,
  ``linear_models``, ``filter_cost``), for the report and the tests;
- what many runs say together (``consistency``: ANEES and ANIS with their χ²
  bounds; ``statistics``; ``figures``: the plots of a sweep, ``quad-ros sweep``).

Nothing here runs the graph. The per-sample figures shared with the nodes
(angle wrap, NEES, χ² band) live in the core (:mod:`quad_ros.core.frames`,
:mod:`quad_ros.core.metrics`).
"""
