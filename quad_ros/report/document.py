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

"""Writing the report: Markdown lines, tables, numbers, and the PNG figures they link to.

The standard library only: ``quad-ros report --help`` reads :data:`REPORT_FILE` here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Sequence

from quad_ros.run.plots import DPI

#: Name of the Markdown file, and of the folder of its figures, inside the output folder.
REPORT_FILE = "report.md"
FIGURE_FOLDER = "figures"


class Document:
    """Markdown lines and the figures they link to."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.figures = folder / FIGURE_FOLDER
        self.figures.mkdir(parents=True, exist_ok=True)
        self.lines: list[str] = []

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def save(self, fig, name: str) -> str:
        """Save ``fig`` as ``figures/name``; returns the relative link."""
        fig.savefig(self.figures / name, dpi=DPI, format="png")
        return f"{FIGURE_FOLDER}/{name}"

    def figure(self, fig, name: str, caption: str) -> str:
        """Save ``fig`` as ``figures/name`` and link it with a caption; returns the link."""
        link = self.save(fig, name)
        self.add(f"![{caption}]({link})", "", f"*{caption}*", "")
        return link


def fmt(value: Any, pattern: str = "{:.3f}") -> str:
    """``value`` formatted with ``pattern``; a dash for a missing or non-finite number."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return pattern.format(value)


def sci(value: float) -> str:
    """One significant digit and an exponent (``0`` for zero)."""
    return f"{value:.1e}" if value != 0.0 else "0"


def table(headings: Sequence[str], rows: Iterable[Sequence[str]],
          align: str | None = None) -> list[str]:
    """Markdown table lines (``align``: ``l`` or ``r`` per column; first left, others right)."""
    align = align or "l" + "r" * (len(headings) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in headings) + " |",
             "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |"
              for row in rows]
    return lines + [""]
