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

"""One angle wrap, one NEES, one χ² band, one consistency check, each against independent values.

The wrap against ``atan2(sin a, cos a)``; the NEES against an explicit inverse
with the angles wrapped by ``atan2``; the band against scipy's χ² distribution
function; the autocorrelation time against the AR(1) closed form; the
consistency check against simulated filters whose covariance is right, too
large and too small. The last test reads the package's source: no other wrap,
NEES or χ² band is left anywhere in it.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import chi2

import quad_ros
from quad_ros.core.metrics import flight as metrics
from quad_ros.core.vehicle.frames import wrap_angle

PACKAGE = Path(quad_ros.__file__).parent


def atan2_wrap(angle):
    return np.arctan2(np.sin(angle), np.cos(angle))


# --- the angle wrap: (−π, π] ------------------------------------------------------------


def test_wrap_angle_is_atan2_of_sin_and_cos_on_a_grid():
    # Multiples of π/8 from −8π to 8π (edges included, exactly as floats give
    # them), with the points just beside them and a fine grid between.
    eighths = np.arange(-64, 65) * (math.pi / 8)
    grid = np.concatenate([eighths, np.nextafter(eighths, np.inf),
                           np.nextafter(eighths, -np.inf), np.linspace(-25.0, 25.0, 20_001)])
    wrapped = wrap_angle(grid)
    assert wrapped.shape == grid.shape
    assert np.all((wrapped > -math.pi) & (wrapped <= math.pi))
    reference = atan2_wrap(grid)
    # On the circle they are the same angle everywhere ...
    assert np.max(np.abs(np.sin(wrapped - reference))) < 1e-13
    assert np.all(np.cos(wrapped - reference) > 0.0)
    # ... and the same number away from the cut at ±π, where atan2 may give
    # either sign for an odd multiple of π rounded to a float.
    away = np.abs(reference) < math.pi - 1e-9
    np.testing.assert_allclose(wrapped[away], reference[away], rtol=0, atol=1e-13)
    # One float at a time gives the same numbers, as floats.
    singles = [wrap_angle(float(a)) for a in grid[::37]]
    assert all(type(v) is float for v in singles)
    np.testing.assert_array_equal(singles, wrapped[::37])


def test_wrap_angle_maps_the_cut_to_plus_pi_and_keeps_angles_in_range_exactly():
    for odd_multiple in (math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 5 * math.pi):
        assert wrap_angle(odd_multiple) == math.pi, odd_multiple
    assert wrap_angle(2 * math.pi) == 0.0 and wrap_angle(-2 * math.pi) == 0.0
    inside = [math.nextafter(-math.pi, 0.0), -1.0, -1e-300, 0.0, 1e-20, 2.5, math.pi]
    for angle in inside:
        assert wrap_angle(angle) == angle  # bit for bit: a small error keeps its digits
    np.testing.assert_array_equal(wrap_angle(np.array(inside)), inside)
    assert wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi, abs=1e-15)
    assert wrap_angle(-7.0) == pytest.approx(2 * math.pi - 7.0, abs=1e-15)
    assert wrap_angle(np.zeros((2, 3)) + 4.0).shape == (2, 3)


# --- the NEES ---------------------------------------------------------------------------


def test_nees_series_is_the_quadratic_form_with_wrapped_angles():
    rng = np.random.default_rng(3)
    n = 8
    root = rng.normal(size=(n, 12, 12))
    P = root @ np.transpose(root, (0, 2, 1)) / 12 + 0.05 * np.eye(12)
    state = rng.normal(size=(n, 12))
    estimate = state + rng.normal(scale=0.2, size=(n, 12))
    state[0, 8], estimate[0, 8] = math.pi - 0.01, -math.pi + 0.01  # yaw 0.02 rad apart
    estimate[1, 6] += 2 * math.pi  # roll off by a whole turn and a little
    estimate[2, 7] -= 4 * math.pi  # pitch by two turns
    error = estimate - state
    error[:, 6:9] = atan2_wrap(error[:, 6:9])
    expected = [e @ np.linalg.inv(p) @ e for e, p in zip(error, P)]
    np.testing.assert_allclose(metrics.nees_series(state, estimate, P), expected, rtol=1e-10)
    assert metrics.nees_series(state, estimate, P)[0] == pytest.approx(
        (error[0] @ np.linalg.inv(P[0]) @ error[0]), rel=1e-10)
    # A block: the error of its entries against their marginal covariance.
    for index in (metrics.POSE_INDEX, metrics.TWIST_INDEX, np.array([3, 4, 5])):
        block = [e[index] @ np.linalg.inv(p[np.ix_(index, index)]) @ e[index]
                 for e, p in zip(error, P)]
        np.testing.assert_allclose(metrics.nees_series(state, estimate, P, index), block,
                                   rtol=1e-10)


def test_nees_series_refuses_other_shapes():
    with pytest.raises(ValueError, match="12"):
        metrics.nees_series(np.zeros((3, 6)), np.zeros((3, 6)), np.tile(np.eye(6), (3, 1, 1)))
    with pytest.raises(ValueError, match="12"):
        metrics.nees_series(np.zeros((3, 12)), np.zeros((3, 12)), np.eye(12))


# --- the χ² band ------------------------------------------------------------------------


@pytest.mark.parametrize("dof", [1, 3, 6, 12])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
@pytest.mark.parametrize("samples", [1, 5, 40, 1000])
def test_nees_band_holds_the_confidence_of_the_chi_square_of_the_sum(dof, confidence, samples):
    # The mean of `samples` values is χ²(dof·samples)/samples: each end leaves
    # (1 − confidence)/2 outside, by scipy's distribution function.
    low, high = metrics.nees_band(dof, confidence, samples)
    tail = (1.0 - confidence) / 2.0
    assert chi2.cdf(low * samples, dof * samples) == pytest.approx(tail, rel=1e-9)
    assert chi2.sf(high * samples, dof * samples) == pytest.approx(tail, rel=1e-9)


# --- one run's consistency ----------------------------------------------------------------


def ar1(rng, rho, shape):
    """Unit-variance AR(1) series along axis 0: x_k = ρ x_{k−1} + √(1 − ρ²) w_k, stationary
    from the first sample (x_{−1} drawn from N(0, 1))."""
    start = rho * rng.standard_normal((1, *shape[1:]))
    return lfilter([math.sqrt(1.0 - rho * rho)], [1.0, -rho], rng.standard_normal(shape),
                   axis=0, zi=start)[0]


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9, 0.98])
def test_integrated_autocorrelation_time_is_the_ar1_closed_form(rho):
    # The estimate's relative spread is about √(2(2M + 1)/N) for a window of M
    # lags: 0.1 for ρ = 0.98 (τ = 99, M ≈ 500) over 2·10⁵ samples, 3.5 % over 8 series.
    rng = np.random.default_rng(11)
    n = 200_000
    series = [ar1(rng, rho, (n,)) for _ in range(8)]
    taus = [metrics.integrated_autocorrelation_time(x) for x in series]
    assert np.mean(taus) == pytest.approx((1 + rho) / (1 - rho), rel=0.12)
    counts = [metrics.effective_sample_count(x) for x in series]
    assert np.mean(counts) == pytest.approx(n * (1 - rho) / (1 + rho), rel=0.15)


def test_autocorrelation_of_a_constant_series_and_bad_input():
    assert metrics.integrated_autocorrelation_time(np.full(100, 3.0)) == 1.0
    assert metrics.effective_sample_count(np.full(100, 3.0)) == 100
    with pytest.raises(ValueError):
        metrics.integrated_autocorrelation_time(np.zeros((10, 2)))


def test_consistency_check_passes_a_right_covariance_and_fails_a_wrong_one():
    # Filters whose errors are correlated over about 100 samples, as a 100 Hz
    # estimate is over a second: 12 whitened AR(1) components, ρ = 0.99 (the
    # NEES decorrelates over τ ≈ 100 samples), 10⁴ samples a run, 200 runs.
    rng = np.random.default_rng(5)
    verdicts = {"right": [], "1.5x too large": [], "1.5x too small": []}
    one_sample = metrics.nees_band(12)
    held_by_one_sample_band = 0
    effective = []
    rounds = 200
    for _ in range(rounds):
        errors = ar1(rng, 0.99, (10_000, 12))
        nees = np.sum(errors ** 2, axis=1)  # P = I: eᵀP⁻¹e
        right = metrics.nees_consistency(nees)
        verdicts["right"].append(right.verdict)
        cautious = metrics.nees_consistency(nees / 1.5)
        verdicts["1.5x too large"].append(cautious.verdict)
        verdicts["1.5x too small"].append(metrics.nees_consistency(nees * 1.5).verdict)
        held_by_one_sample_band += one_sample[0] <= cautious.mean <= one_sample[1]
        effective.append(right.effective_samples)
    share = {k: {v: np.mean(np.array(x) == v) for v in set(x)} for k, x in verdicts.items()}
    print(share, np.percentile(effective, [5, 50, 95]))
    assert 80 <= np.median(effective) <= 125  # N/τ = 10⁴(1 − ρ²)/(1 + ρ²) = 100.5
    # 95 % nominal; the estimated τ runs a little short for a series this long.
    assert share["right"].get("consistent", 0.0) >= 0.88
    assert share["1.5x too large"].get("cautious", 0.0) >= 0.99
    assert share["1.5x too small"].get("overconfident", 0.0) >= 0.99
    # The one-sample band [4.40, 23.34] cannot tell: it holds every cautious mean.
    assert held_by_one_sample_band == rounds


def test_consistency_figures_of_a_known_series():
    nees = np.r_[np.full(50, 2.0), np.full(40, 12.0), np.full(10, 30.0)]
    check = metrics.nees_consistency(nees)
    assert (check.dof, check.samples) == (12, 100)
    assert check.mean == pytest.approx((100 + 480 + 300) / 100)
    assert (check.below_pct, check.inside_pct, check.above_pct) == (50.0, 40.0, 10.0)
    assert check.mean_band == metrics.nees_band(12, samples=check.effective_samples)
    assert check.covariance_ratio == pytest.approx(12 / check.mean)


# --- one of each, and no other --------------------------------------------------------------

#: Where each may be written: (module, function) of the package.
WRAP_AT = {("core/vehicle/frames.py", "wrap_angle")}
NEES_FUNCTIONS = {("core/metrics/flight.py", name) for name in
                  ("nees_band", "nees_series", "nees_inside_pct", "nees_consistency",
                   "NeesConsistency")} | {
    ("sweep/consistency.py", "nees_of_run")}  # a run's blocks, each by nees_series
#: χ² quantiles: the band, and the innovation gates' one-sided threshold.
CHI2_AT = {("core/metrics/flight.py", "nees_band"),
           ("core/estimation/gates.py", "gate_threshold")}
#: Names that take χ² quantiles or distribution values from scipy.
CHI2_NAMES = {"chi2", "chdtri", "chdtr", "chdtrc", "gammaincinv", "gammaincc"}


def _source_name(node: ast.AST) -> str:
    return ast.unparse(node).lower()


def findings(path: Path) -> list[tuple[str, str, str]]:
    """(kind, enclosing function, code) of every wrap, NEES or χ² quantile in ``path``."""
    tree = ast.parse(path.read_text())
    found = []

    def visit(node: ast.AST, function: str) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = node.name.lower()
            if "wrap" in name and not name.endswith("wrapper"):
                found.append(("wrap", node.name, f"def {node.name}"))
            if "nees" in name and not name.endswith("_figure"):  # a figure draws, not computes
                found.append(("nees", node.name, f"def {node.name}"))
            if "chi2" in name or "chi_square" in name:
                found.append(("chi2", node.name, f"def {node.name}"))
            function = node.name
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mod):
            divisor = _source_name(node.right)
            if "pi" in divisor or "tau" in divisor:
                found.append(("wrap", function, ast.unparse(node)))
        if isinstance(node, ast.Call):
            callee = _source_name(node.func)
            arguments = [_source_name(a) for a in node.args]
            if callee.split(".")[-1] in ("atan2", "arctan2") and len(arguments) == 2 and \
                    "sin(" in arguments[0] and "cos(" in arguments[1]:
                found.append(("wrap", function, ast.unparse(node)))
            if callee.split(".")[-1] in ("remainder", "mod", "fmod") and \
                    any("pi" in a for a in arguments):
                found.append(("wrap", function, ast.unparse(node)))
            if "einsum" in callee and arguments and arguments[0].replace(" ", "") in (
                    "'ni,ni->n'", "'ni,nij,nj->n'", "'i,ij,j'"):
                found.append(("nees", function, ast.unparse(node)))
            if callee.split(".")[0] in CHI2_NAMES or callee.split(".")[-1] in CHI2_NAMES:
                found.append(("chi2", function, ast.unparse(node)))
        for child in ast.iter_child_nodes(node):
            visit(child, function)

    visit(tree, "<module>")
    return found


def test_findings_see_the_copies_the_package_used_to_have(tmp_path):
    # The check itself, on the forms the package wrote before there was one of each.
    source = tmp_path / "copies.py"
    source.write_text(
        "import math\nimport numpy as np\nfrom scipy.stats import chi2\n"
        "def step(e):\n    e[8] = (e[8] + math.pi) % (2.0 * math.pi) - math.pi\n"
        "def gap(a):\n    return np.arctan2(np.sin(a), np.cos(a))\n"
        "def nees_series(e, s):\n    return np.einsum('ni,ni->n', e, s)\n"
        "def chi2_band(dof):\n    return chi2.ppf(0.025, dof), chi2.ppf(0.975, dof)\n"
        "def _wrap(a):\n    return math.remainder(a, 2 * math.pi)\n")
    kinds = [(kind, function) for kind, function, _ in findings(source)]
    assert kinds.count(("wrap", "step")) == 1
    assert ("wrap", "gap") in kinds and ("wrap", "_wrap") in kinds
    assert ("nees", "nees_series") in kinds and kinds.count(("chi2", "chi2_band")) == 3


def test_one_wrap_one_nees_one_chi_square_band_in_the_package():
    misplaced = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = path.relative_to(PACKAGE).as_posix()
        for kind, function, code in findings(path):
            allowed = {"wrap": WRAP_AT, "nees": NEES_FUNCTIONS, "chi2": CHI2_AT}[kind]
            if (module, function) not in allowed:
                misplaced.append(f"{module}: {function}: {kind}: {code}")
    assert not misplaced, "\n".join(misplaced)
    # And the allowed ones are where they are said to be.
    for module, function in WRAP_AT | CHI2_AT:
        assert any(f == function for _, f, _ in findings(PACKAGE / module)), (module, function)
