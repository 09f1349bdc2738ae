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

"""The ``quad-ros`` command.

``quad-ros run SCENARIO`` flies a scenario in the numerical core's closed loop
and writes ``metrics.json`` and ``params.yaml`` to the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

from .core.params import ParameterError, load_run_parameters, scenario_names
from .core.simulation import simulate


def _default_out(scenario: str) -> Path:
    return Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{scenario}"


def command_run(args: argparse.Namespace) -> int:
    """Fly one scenario and write its outputs."""
    sections = load_run_parameters(args.scenario, args.profile)
    result = simulate(sections, seed=args.seed, duration_s=args.duration)
    out = Path(args.out) if args.out else _default_out(args.scenario)
    out.mkdir(parents=True, exist_ok=True)
    figures = result.metrics()
    figures["profile"] = args.profile
    (out / "metrics.json").write_text(json.dumps(figures, indent=2) + "\n")
    params = {pattern: {"ros__parameters": values} for pattern, values in sections.items()}
    (out / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    print(f"{args.scenario}: {figures['sim_time_s']:.1f} s sim in {figures['wall_time_s']:.2f} s "
          f"(real-time factor {figures['real_time_factor']:.1f})")
    for key in ("tracking_rmse_m", "within_0_15m_pct", "estimation_rmse_m", "landing_error_m"):
        value = figures.get(key)
        print(f"  {key}: {'-' if value is None else f'{value:.3f}'}")
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``quad-ros``."""
    parser = argparse.ArgumentParser(prog="quad-ros", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario and write bag-free outputs")
    run.add_argument("scenario", help=f"one of: {', '.join(scenario_names())}")
    run.add_argument("--out", help="output folder (default: runs/<time>-<scenario>)")
    run.add_argument("--seed", type=int, default=None, help="run seed (default: the YAML's)")
    run.add_argument("--profile", default="default", help="parameter profile: default or seed")
    run.add_argument("--duration", type=float, default=None, help="sim seconds to run")
    run.set_defaults(func=command_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input gives one line on stderr and exit code 2, never a traceback."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ParameterError as error:
        print(f"quad-ros: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
