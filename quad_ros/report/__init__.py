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

"""``quad-ros report``: the four studies of the source (Q1–Q4), reproduced through the graph.

:func:`write_report` flies every run a study needs through the node graph, in
this process (:mod:`.runs`), reads each back from its bag, and writes
``report.md`` with its PNG figures in ``figures/`` (:mod:`.sections`,
:mod:`.document`): plain Markdown, relative image links, readable on GitHub.
Figures that :mod:`quad_ros.run.plots` draws are reused; the few drawn here
(:mod:`.figures`) are the ones it has no counterpart for (analytic overlays,
linear against nonlinear, eigenvalues, NEES, the source's formulas against the
corrected ones). A handful of numbers are computed offline with the core
(:mod:`.analytic`, :mod:`.linear_models`, :mod:`.filter_cost`), and the report says
so: the source's operating point γ = 0, the controller designs and the filter costs.

``quick=True`` shortens every run to a few seconds and skips the ``seed``-profile
table, but still writes every section and figure (for tests).
"""

from quad_ros.report.command import write_report
from quad_ros.report.document import FIGURE_FOLDER, REPORT_FILE

__all__ = ["FIGURE_FOLDER", "REPORT_FILE", "write_report"]
