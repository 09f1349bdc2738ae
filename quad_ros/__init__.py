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

"""quad_ros: a quadcopter simulated and flown through noisy sensors, a Kalman filter and LQR."""

import os

# The matrices here are 12x12: a multi-threaded BLAS only adds thread hand-offs
# (an EKF predict was seen at 10 ms instead of 0.1 ms on a busy 2-core machine).
# Set before numpy loads its BLAS; a value chosen by the user is kept.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

__version__ = "0.1.0"
