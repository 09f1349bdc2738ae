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

"""The barometer: static pressure, ``sensor_msgs/FluidPressure`` on ``baro/pressure``.

The pressure of the International Standard Atmosphere's troposphere (ISO 2533,
the US Standard Atmosphere 1976 below 11 km) at the vehicle's height, with a
constant offset of the sensor's own (``bias_pa``) and Gaussian noise:

    p(h) = p0 · (1 − L·h / T0) ^ (g0·M / (R·L))

``h`` is the datum's altitude plus the true height ``z`` of the ``map``
frame. The formula wants a geopotential height above mean sea level; the
datum's altitude is ellipsoidal (WGS84) and stands in for it here. The two
differ by the geoid's undulation (some 50 m at the default datum) and, above
the datum, by a few centimetres of geopotential against geometric height; the
sensor and the estimator make the same substitution, so in the simulation it
cancels, where a real barometer's height would be off by it (and by the
day's weather) as by a constant offset.

The estimator inverts the formula to a height, subtracts the datum's altitude
and fuses the result as a direct measurement of ``z`` (one value), with the
variance carried through the inverse's slope. It knows nothing of the
sensor's offset: a ``bias_pa`` of ``b`` reads as a height error of about
``−b / 11.5`` m at the default datum (the pressure falls by 11.5 Pa per metre
there), which the filter then weighs against the GPS height. ``use_baro``
switches the channel on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quad_ros.core.estimation.gates import INVALID_COVARIANCE
from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.core.params.getters import get_float, get_positive
from quad_ros.core.sensors.checks import (INVALID, MARKED_UNKNOWN, NONFINITE, all_finite,
                                          floats)
from quad_ros.core.sensors.spec import (Channel, FaultField, Fusion, SensorModel, SensorSpec,
                                        Truth, rate_parameter, seed_parameter)

#: The ISA's sea-level pressure p0, Pa.
SEA_LEVEL_PRESSURE_PA = 101325.0
#: The ISA's sea-level temperature T0, K.
SEA_LEVEL_TEMPERATURE_K = 288.15
#: The troposphere's temperature lapse rate L, K/m.
LAPSE_RATE_KPM = 0.0065
#: Standard gravity g0, m/s².
STANDARD_GRAVITY_MPS2 = 9.80665
#: Molar mass of dry air M, kg/mol.
MOLAR_MASS_KGPMOL = 0.0289644
#: Universal gas constant R, J/(mol·K).
GAS_CONSTANT_JPMOLK = 8.3144598
#: The formula's exponent g0·M/(R·L), dimensionless (5.2558).
EXPONENT = STANDARD_GRAVITY_MPS2 * MOLAR_MASS_KGPMOL / (GAS_CONSTANT_JPMOLK * LAPSE_RATE_KPM)
#: Hydrostatic factor g0·M/R of ``dp/dh = −p·g0·M / (R·T)``, K/m.
_HYDROSTATIC_KPM = STANDARD_GRAVITY_MPS2 * MOLAR_MASS_KGPMOL / GAS_CONSTANT_JPMOLK

#: Heights the formula holds for, m: from the bottom of ISO 2533's table (−2 km)
#: to the tropopause (11 km), where the lapse rate ends.
LOWEST_HEIGHT_M = -2000.0
TROPOPAUSE_HEIGHT_M = 11000.0

#: ``FluidPressure.variance`` of a reading whose variance is not known: the
#: message defines 0 as "variance unknown" (it has no covariance array for
#: REP-145's element 0 of −1). So a barometer without noise cannot be said on
#: it, and ``sigma_pa`` is > 0.
UNKNOWN_VARIANCE = 0.0
#: REP-145's mark of a field not provided, which the other sensors' covariances
#: carry: read as unknown here too.
NOT_PROVIDED_VARIANCE = -1.0
_NAN = float("nan")


def pressure_pa(height_m: float) -> float:
    """The ISA pressure at geopotential height ``height_m`` (m), Pa (troposphere).

    Above ``T0 / L`` (44.3 km, far outside the troposphere) the formula has no
    real value; it gives 0 there."""
    base = 1.0 - LAPSE_RATE_KPM * height_m / SEA_LEVEL_TEMPERATURE_K
    return SEA_LEVEL_PRESSURE_PA * max(base, 0.0) ** EXPONENT


def height_m(pressure: float) -> float:
    """The geopotential height at which the ISA's pressure is ``pressure`` (Pa, > 0), m:
    the inverse of :func:`pressure_pa`."""
    return (SEA_LEVEL_TEMPERATURE_K / LAPSE_RATE_KPM
            * (1.0 - (pressure / SEA_LEVEL_PRESSURE_PA) ** (1.0 / EXPONENT)))


def pressure_slope_papm(pressure: float) -> float:
    """``dp/dh`` of the formula where its pressure is ``pressure`` (Pa, > 0), Pa/m (< 0):
    the hydrostatic ``−p·g0·M / (R·T)`` at the temperature ``T = T0·(p/p0)^(1/n)``
    of that height."""
    temperature = (SEA_LEVEL_TEMPERATURE_K
                   * (pressure / SEA_LEVEL_PRESSURE_PA) ** (1.0 / EXPONENT))
    return -pressure * _HYDROSTATIC_KPM / temperature


#: The pressures of the formula's heights, Pa: from the tropopause's up to the lowest
#: height's (about 22 632 Pa to 127 774 Pa).
LOWEST_PRESSURE_PA = pressure_pa(TROPOPAUSE_HEIGHT_M)
HIGHEST_PRESSURE_PA = pressure_pa(LOWEST_HEIGHT_M)


@dataclass(frozen=True)
class BaroParams:
    """Barometer configuration (``/**/baro``).

    Attributes
    ----------
    rate_hz : float, Hz (> 0).
    sigma_pa : float, noise σ of the pressure, Pa (> 0: a variance of 0 is the
        message's "unknown").
    bias_pa : float, the sensor's constant offset on the pressure, Pa.
    datum : GeodeticDatum, the map origin (its altitude is the height of ``z = 0``).
    seed : int, component seed (≥ 0).
    """

    rate_hz: float = 20.0
    sigma_pa: float = 1.2
    bias_pa: float = 0.0
    datum: GeodeticDatum = GeodeticDatum()
    seed: int = 5

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> "BaroParams":
        """Build from the baro node's flat parameters; raise ``ParameterError``."""
        return cls(rate_hz=rate_parameter(values, "baro"),
                   sigma_pa=get_positive(values, "sigma_pa"),
                   bias_pa=get_float(values, "bias_pa"),
                   datum=GeodeticDatum.from_params(values), seed=seed_parameter(values))


@dataclass(frozen=True, slots=True)
class BaroSample:
    """One barometer sample, the content of a ``sensor_msgs/FluidPressure``.

    Attributes
    ----------
    fluid_pressure_pa : float, static pressure, Pa.
    variance_pa2 : float, its variance σ², Pa² (> 0); :data:`UNKNOWN_VARIANCE`
        (0, the message's "unknown") when the sensor has no reading.
    """

    fluid_pressure_pa: float
    variance_pa2: float


class BaroSensor(SensorModel):
    """The ISA pressure at the true height, plus the sensor's offset and Gaussian
    noise; one standard normal per sample."""

    def __init__(self, params: BaroParams, rng: Any) -> None:
        super().__init__(params, rng)
        self.variance_pa2 = params.sigma_pa * params.sigma_pa

    def measure(self, truth: Truth) -> BaroSample:
        """A noisy sample of the pressure at the height ``datum altitude + z`` (m)."""
        p = self.params
        noise = float(self.rng.standard_normal())
        pressure = pressure_pa(p.datum.altitude_m + truth.state[2])
        return BaroSample(pressure + p.bias_pa + p.sigma_pa * noise, self.variance_pa2)

    def fault_values(self, sample: BaroSample) -> list[list[float]]:
        """The pressure, Pa."""
        return [[sample.fluid_pressure_pa]]

    def with_fault_values(self, sample: BaroSample,
                          values: Sequence[Sequence[float]]) -> BaroSample:
        return BaroSample(values[0][0], sample.variance_pa2)

    def invalid_sample(self) -> BaroSample:
        """A NaN pressure and the variance unknown (0, as ``FluidPressure`` marks it)."""
        return BaroSample(_NAN, UNKNOWN_VARIANCE)


def fuse_height(kalman: Any, sample: BaroSample, fusion: Fusion) -> str:
    """A pressure (Pa) and its variance (Pa²) checked, turned into the height ``z`` of
    the ``map`` frame (the formula's inverse less the datum's altitude) with the
    variance ``σ_p² / (dp/dh)²``, and fused as a direct measurement of ``z``.

    A variance of 0 (the message's "unknown", an outage's mark) or −1 (REP-145's
    "not provided") is :data:`MARKED_UNKNOWN`, a NaN or an infinity
    :data:`NONFINITE`, a pressure outside the formula's heights (−2 km to
    11 km: a non-positive one among them) :data:`INVALID`, another negative
    variance :data:`INVALID_COVARIANCE`.
    """
    numbers = floats((sample.fluid_pressure_pa, sample.variance_pa2), 2)
    if numbers is None:
        return INVALID
    pressure, variance = numbers
    if variance in (UNKNOWN_VARIANCE, NOT_PROVIDED_VARIANCE):
        return MARKED_UNKNOWN
    if not all_finite(numbers):
        return NONFINITE
    if not LOWEST_PRESSURE_PA <= pressure <= HIGHEST_PRESSURE_PA:
        return INVALID
    if variance < 0.0:
        return INVALID_COVARIANCE
    z = height_m(pressure) - fusion.datum.altitude_m
    slope = pressure_slope_papm(pressure)
    return kalman.update_block([z], slice(2, 3), [[variance / (slope * slope)]], fusion.gate)


SPEC = SensorSpec(
    name="baro", summary="static pressure (ISA troposphere)",
    topic="baro/pressure", message="sensor_msgs/msg/FluidPressure",
    fields={"fluid_pressure": "fluid_pressure_pa", "variance": "variance_pa2"},
    inputs=("odom",), params=BaroParams, model=BaroSensor, sample=BaroSample,
    channels=(Channel("baro", dof=1, gate_key="baro_sd", label="barometric height",
                      fuse=fuse_height, enabled_by="use_baro"),),
    fault_fields=(FaultField("pressure_bias_pa", "pressure_outlier_pa", size=1),))
