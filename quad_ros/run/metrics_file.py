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


"""``metrics.json``: the one function every run writes it with, always valid JSON.

JSON has no NaN or infinity: Python's ``json`` writes them as bare ``NaN`` and
``Infinity``, which strict readers (``jq``, JavaScript, ``json.loads`` with a
``parse_constant`` that refuses them) do not accept. So every non-finite
number among the figures is written as ``null``, and why under
``null_reasons`` (``{figure: reason}``; a nested figure by its dotted path, as
``faults.gps.outage.max_error_m``, an item of a list by its index, as
``final_position_m.2``). A reason a figure already carries (one the figures
gave themselves, such as a singular covariance) is kept. ``allow_nan=False``
guards that nothing non-finite slips through.

``quad-ros run`` (and ``--core``), ``quad-ros metrics`` and every run of
``quad-ros sweep`` go through :func:`metrics_text`.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

#: The file of a run's folder holding its figures.
METRICS_FILE = "metrics.json"

#: The key of the figures' reasons for their nulls.
NULL_REASONS = "null_reasons"


def _plain(value: Any, path: str, reasons: dict[str, str]) -> Any:
    """``value`` as JSON can hold it: numpy scalars and arrays as Python ones, tuples
    as lists, a non-finite number as ``None`` (its reason added under ``path``)."""
    if isinstance(value, Mapping):
        return {str(key): _plain(item, f"{path}.{key}" if path else str(key), reasons)
                for key, item in value.items()}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ndarray":
        return [_plain(item, f"{path}.{i}", reasons) for i, item in enumerate(list(value))]
    if hasattr(value, "item") and callable(value.item):  # a numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        reasons.setdefault(path, f"non-finite: {value}")
        return None
    return value


def json_ready(figures: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``figures`` that JSON holds as it is: non-finite numbers ``null``,
    each with its reason under :data:`NULL_REASONS` (present only when there is one)."""
    given = figures.get(NULL_REASONS) or {}
    reasons: dict[str, str] = {str(key): str(reason) for key, reason in given.items()}
    plain = _plain({k: v for k, v in figures.items() if k != NULL_REASONS}, "", reasons)
    if reasons:
        plain[NULL_REASONS] = reasons
    return plain


def metrics_text(figures: Mapping[str, Any]) -> str:
    """The text of ``metrics.json`` for ``figures``: valid JSON whatever they hold."""
    return json.dumps(json_ready(figures), indent=2, allow_nan=False) + "\n"


def write_metrics(path: str | Path, figures: Mapping[str, Any]) -> None:
    """Write ``metrics.json`` at ``path``: all of it or, if the write fails, the file
    as it was (a temporary file beside it, renamed onto it once complete)."""
    path = Path(path)
    text = metrics_text(figures).encode()
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    # os.open with 0o666 lets the umask decide the mode, as write_text would.
    handle = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(text)
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
