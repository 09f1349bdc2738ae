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

"""The output folder of a run, checked before anything is written.

A run writes ``params.yaml``, ``bag/``, ``metrics.json`` and ``plots/`` into
one folder. An earlier run's folder is refused and left untouched; a folder
that cannot be made or written (read-only, a parent that is a file, a name
too long) is refused with the system's reason, in one line, before the run
starts.
"""

from __future__ import annotations

import tempfile
from pathlib import Path


class OutputFolderError(ValueError):
    """The output folder cannot hold this run."""


#: What a run writes: any of these makes a folder an earlier run's.
RUN_FILES = ("bag", "metrics.json", "params.yaml", "plots")


def prepare_output_folder(out: Path) -> Path:
    """Make ``out`` (and its parents) and check a file can be written in it.

    Raises :class:`OutputFolderError` with one line saying why not.
    """
    try:
        earlier = [name for name in RUN_FILES if (out / name).exists()]
        if earlier:
            raise OutputFolderError(f"{out} holds a run already ({', '.join(earlier)}): "
                                    f"choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-check-"):
            pass
    except OSError as error:
        reason = error.strerror or str(error)
        raise OutputFolderError(f"cannot write the run to {out}: {reason}") from error
    return out
