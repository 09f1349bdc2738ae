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

"""``quad-ros bench``: the figures it writes and how they relate."""

from __future__ import annotations

import json

import pytest

from quad_ros import cli


def test_bench_quick_writes_the_figures(tmp_path):
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--profile", "--runs", "1", "--duration", "1",
                     "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    for key in ("rtf_core", "rtf_in_process", "graph_overhead", "round_latency_ms"):
        assert key in report
    assert report["rtf_core"] > 0 and report["rtf_in_process"] > 0
    assert report["graph_overhead"] == pytest.approx(report["rtf_core"] / report["rtf_in_process"])
    assert report["round_latency_ms"]["p99"] >= report["round_latency_ms"]["p50"] > 0
    # Each median is of the runs listed beside it.
    for key in ("rtf_core", "rtf_in_process"):
        assert len(report["every_run"][key]) == report["runs_per_figure"] == 1
        assert report[key] == report["every_run"][key][0]
    # The profile times the roles' callbacks; together they fit in a tick's wall time.
    profile = dict(report["profile_us_per_tick"])
    tick_us = profile.pop("(wall time of a tick)")
    for role in ("plant.", "estimator.", "controller.", "gyro.", "Recorder"):
        assert any(name.startswith(role) for name in profile), role
    assert 0 < sum(profile.values()) < tick_us
