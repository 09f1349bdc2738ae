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

"""Parameter files and validation: one source of truth, clear errors naming the key."""

import math

import pytest

from quad_ros.core.params.limits import MAX_PHYSICS_RATE_HZ, check_limits
from quad_ros.core.params.getters import (Constraint, ParameterError, collect_constraints, get_bool,
                                          get_float, get_int, get_positive, get_str, get_vector)
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.known_keys import check_known_keys
from quad_ros.core.params.files import (config_path, load_parameter_file, load_profile,
                                        load_run_parameters, merge_sections, node_parameters,
                                        run_parameter_files, scenario_names)
from quad_ros.core.params.explore import (constraint_text, explore_builder, parameter_constraints,
                                          static_bounds)
from quad_ros.core.params.descriptions import (describe_parameter, mentions_unit,
                                               parameter_comments, parameter_description, unit_of)
from quad_ros.core.params.read_only import read_only_reason
from quad_ros.core.trajectory import trajectory_from_params
from quad_ros.core.vehicle.wind import WindParams


def test_default_profile_holds_the_course_template_vehicle():
    vehicle = VehicleParams.from_params(load_profile("default"))
    assert vehicle == VehicleParams()  # the dataclass defaults: docs/model.md, "The vehicle"
    assert vehicle.hover_gamma == pytest.approx(0.3 * 9.8 / 4)
    assert vehicle.wind_drag_factor == pytest.approx(0.5 * 1.225 * 0.08 * 0.1)


@pytest.mark.parametrize("key", ["vehicle.mass_kg", "vehicle.inertia_kgm2", "vehicle.gamma_max"])
def test_missing_key_is_named(key):
    values = load_profile("default")
    del values[key]
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        VehicleParams.from_params(values)


@pytest.mark.parametrize("key, bad, why", [
    ("vehicle.mass_kg", -0.3, "must be >"),
    ("vehicle.mass_kg", float("nan"), "finite"),
    ("vehicle.arm_length_m", float("inf"), "finite"),
    ("vehicle.linear_drag_nspm", -1.0, "must be >="),
    ("vehicle.mass_kg", "heavy", "must be a number"),
    ("vehicle.mass_kg", True, "must be a number"),
    ("vehicle.inertia_kgm2", [1.0, 1.0], "3 elements"),
    ("vehicle.inertia_kgm2", [1.0, 0.0, 0.4], r"inertia_kgm2\[1\]"),
    ("vehicle.gamma_max", 0.5, "cannot hover"),
])
def test_bad_values_raise_one_line_naming_the_key(key, bad, why):
    values = load_profile("default")
    values[key] = bad
    with pytest.raises(ParameterError, match=why) as caught:
        VehicleParams.from_params(values)
    message = str(caught.value)
    assert key.split("[")[0] in message and "\n" not in message


def test_parameter_error_is_a_value_error():
    assert issubclass(ParameterError, ValueError)


def test_node_sections_overlay_the_shared_one(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    a: 1\n    nested: {b: 2}\n"
                    "/**/gps:\n  ros__parameters:\n    a: 3\n")
    sections = load_parameter_file(path)
    assert node_parameters(sections, "gps") == {"a": 3, "nested.b": 2}
    assert node_parameters(sections, "imu") == {"a": 1, "nested.b": 2}


def test_bad_files_are_reported(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        load_parameter_file(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  parameters: {a: 1}\n")
    with pytest.raises(ParameterError, match="ros__parameters"):
        load_parameter_file(bad)
    broken = tmp_path / "broken.yaml"
    broken.write_text("/**: [unclosed\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_parameter_file(broken)


def test_seed_profile_overlays_default():
    sections = load_run_parameters("mission", "seed")
    gps = node_parameters(sections, "gps")
    assert gps["control_rate_hz"] == 10.0 and gps["sigma_m"] == [1.0, 1.0, 1.0]
    assert gps["seed"] == load_profile("default", "gps")["seed"]  # untouched keys stay
    assert [p.name for p in run_parameter_files("mission", "seed")] == [
        "default.yaml", "seed.yaml", "mission.yaml"]


def test_scenarios_ship_and_unknown_ones_are_refused():
    assert {"hover", "free_fall", "yaw_spin", "linear_vs_nonlinear", "mission",
            "mission_noisy", "circle"} <= set(scenario_names())
    with pytest.raises(ParameterError, match="unknown scenario 'moon'"):
        load_run_parameters("moon")


def test_every_scenario_names_itself_and_loads():
    for name in scenario_names():
        shared = node_parameters(load_run_parameters(name), "plant")
        assert shared["scenario.name"] == name
        assert math.isfinite(shared["scenario.duration_s"])


def test_merge_keeps_later_values():
    merged = merge_sections({"/**": {"a": 1, "b": 1}}, {"/**": {"b": 2}, "/**/x": {"c": 3}})
    assert merged == {"/**": {"a": 1, "b": 2}, "/**/x": {"c": 3}}


# --- numbers read as ROS reads them --------------------------------------------------


def _load_value(tmp_path, text):
    path = tmp_path / "numbers.yaml"
    path.write_text(f"/**:\n  ros__parameters:\n    value: {text}\n")
    return load_parameter_file(path)["/**"]["value"]


@pytest.mark.parametrize("text, number", [
    ("1.0e12", 1.0e12), ("1e12", 1.0e12), ("5e-1", 0.5), (".5", 0.5), ("-2E+3", -2000.0),
    ("1.", 1.0), ("+3e0", 3.0), ("0.25", 0.25),
])
def test_exponent_and_dot_forms_load_as_floats(tmp_path, text, number):
    # PyYAML alone (YAML 1.1) reads 1e12, 5e-1, -2E+3 and 1.0e12 as strings;
    # rcl's parser reads them as doubles, and so must the core.
    value = _load_value(tmp_path, text)
    assert type(value) is float and value == number


@pytest.mark.parametrize("text, expected", [
    ("12", 12), ("-7", -7), ("0", 0), ("true", True), ("false", False),
    ('"1e3"', "1e3"), ("'12'", "12"), ("1e3x", "1e3x"), ("2026-01-01", "2026-01-01"),
])
def test_ints_bools_and_strings_keep_their_types(tmp_path, text, expected):
    value = _load_value(tmp_path, text)
    assert type(value) is type(expected) and value == expected


def test_numbers_inside_lists_load_as_ros_reads_them(tmp_path):
    # A list is of one type, as rcl requires (a mixed one is refused: test_parameter_files).
    assert _load_value(tmp_path, "[1e3, 2.5e-1, 7.5]") == [1000.0, 0.25, 7.5]
    assert [type(v) for v in _load_value(tmp_path, "[1e3, 2.5e-1, 7.5]")] == [float] * 3
    assert [type(v) for v in _load_value(tmp_path, "[7, 8]")] == [int, int]


# --- descriptions from the YAML's comments --------------------------------------------


def test_every_default_parameter_has_a_description_with_its_unit():
    sections = load_parameter_file(config_path("default"))
    comments = parameter_comments(config_path("default"))
    assert set(comments) == set(sections)
    for section, values in sections.items():
        assert set(comments[section]) == set(values), section  # every key, no stray one
        for key in values:
            assert comments[section][key], f"{section} {key} has no comment"
            text = describe_parameter(section.rsplit("/", 1)[-1], key)
            assert len(text.split()) >= 3, f"{section} {key}: {text!r}"  # more than a unit
            unit = unit_of(key)
            if unit:
                assert mentions_unit(text, unit), f"{section} {key}: {text!r} lacks {unit}"


@pytest.mark.parametrize("key, unit", [
    ("physics_rate_hz", "Hz"), ("vehicle.gravity_mps2", "m/s^2"), ("circle.speed_mps", "m/s"),
    ("process_sigma.rate_radps2", "rad/s^2"), ("sigma_radps", "rad/s"), ("yaw_rad", "rad"),
    ("map_datum.latitude_deg", "deg"), ("vehicle.frontal_area_m2", "m^2"), ("sigma_m", "m"),
    ("hold_s", "s"), ("vehicle.mass_kg", "kg"), ("vehicle.inertia_kgm2", "kg m^2"),
    ("vehicle.air_density_kgpm3", "kg/m^3"), ("vehicle.linear_drag_nspm", "N s/m"),
    ("run_seed", None), ("model", None), ("vehicles", None),
])
def test_units_come_from_the_name_suffix(key, unit):
    assert unit_of(key) == unit


def test_unit_is_named_as_a_word_and_added_when_missing():
    assert mentions_unit("radius, m.", "m") and mentions_unit("m/s/sqrt(Hz)", "m/s")
    assert not mentions_unit("mass of the vehicle", "m") and not mentions_unit("m^2", "m")
    assert parameter_description("radius_m", "radius of the circle") == (
        "Radius of the circle. Unit: m.")
    assert parameter_description("radius_m", "radius of the circle, m") == (
        "Radius of the circle, m.")
    assert parameter_description("vehicle.linear_drag_nspm", "k_d: drag, N s/m").startswith(
        "k_d: drag")  # a symbol keeps its case


def test_comments_are_read_on_the_line_and_just_above(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        "# header\n"
        "/**:\n"
        "  ros__parameters:\n"
        "    # a note for the file, not for rate_hz\n"
        "\n"
        "    rate_hz: 10.0   # tick rate, Hz\n"
        "    # about the group\n"
        "    group:\n"
        "      # first line above\n"
        "      # second line above\n"
        "      inner_m: 1.0\n"
        "      both_s: 2.0   # on the line\n"
        "      name: 'a # b'   # quoted hash\n"
        "      bare: 3\n"
        "    after: true     # back at the top\n"
        "/**/node:\n"
        "  ros__parameters:\n"
        "    rate_hz: 1.0    # another section's\n")
    assert parameter_comments(path) == {
        "/**": {"rate_hz": "tick rate, Hz",
                "group.inner_m": "first line above second line above",
                "group.both_s": "on the line", "group.name": "quoted hash",
                "group.bare": "", "after": "back at the top"},
        "/**/node": {"rate_hz": "another section's"},
    }


# --- constraints learnt from the getters -------------------------------------------------


def test_getters_return_plain_numbers_outside_a_collection():
    values = {"a": 1.5, "n": 3}
    assert type(get_float(values, "a")) is float and type(get_int(values, "n")) is int
    with collect_constraints():
        assert get_float(values, "a") == 1.5 and get_int(values, "n") == 3


def test_collection_records_each_getter_call():
    values = {"x": 1.0, "n": 2, "b": True, "s": "kf", "v": [1.0, 2.0]}
    with collect_constraints() as found:
        get_positive(values, "x", maximum=5.0)
        get_int(values, "n", minimum=0)
        get_bool(values, "b")
        get_str(values, "s", choices=("kf", "ekf"))
        get_vector(values, "v", 2, minimum=0.0)
    assert found == {
        "x": Constraint("x", "float", minimum=0.0, maximum=5.0, exclusive_minimum=True),
        "n": Constraint("n", "int", minimum=0),
        "b": Constraint("b", "bool"),
        "s": Constraint("s", "str", choices=("kf", "ekf")),
        "v": Constraint("v", "vector", minimum=0.0, length=2),
    }
    with collect_constraints() as again:
        pass
    assert again == {}  # nothing leaks from one collection into the next


def test_a_bound_given_by_another_parameter_is_recorded_as_that_parameter():
    values = load_profile("default", "plant")
    constraints = parameter_constraints(WindParams.from_params, values)
    t1, t2 = constraints["wind.gradient_t1_s"], constraints["wind.gradient_t2_s"]
    assert (t1.minimum, t1.minimum_key) == (None, "wind.gradient_t0_s")
    assert (t2.minimum, t2.minimum_key) == (None, "wind.gradient_t1_s")
    assert static_bounds(constraints, "wind.gradient_t2_s") == (0.0, None)  # through t1 and t0
    vehicle = parameter_constraints(VehicleParams.from_params, values)
    gamma_max = vehicle["vehicle.gamma_max"]
    assert gamma_max.minimum_key == "vehicle.gamma_min" and gamma_max.minimum_key_exclusive
    assert constraint_text(gamma_max) == "> vehicle.gamma_min"
    mass = vehicle["vehicle.mass_kg"]
    assert (mass.minimum, mass.exclusive_minimum, mass.maximum) == (0.0, True, None)
    assert constraint_text(mass) == "> 0"


def test_two_checks_of_one_key_merge_to_the_tighter_bounds():
    a = Constraint("k", "float", minimum=0.0, exclusive_minimum=False, maximum=10.0)
    b = Constraint("k", "float", minimum=0.0, exclusive_minimum=True, maximum=5.0)
    c = Constraint("k", "float", minimum=1.0, choices=None)
    assert a.merged(b) == Constraint("k", "float", minimum=0.0, exclusive_minimum=True,
                                     maximum=5.0)
    assert b.merged(c) == Constraint("k", "float", minimum=1.0, maximum=5.0)


def test_exploring_the_choices_reaches_the_branches_not_taken():
    values = load_profile("default", "reference")
    assert values["trajectory"] == "mission"
    taken = parameter_constraints(trajectory_from_params, values, explore=False)
    assert "mission.circle_radius_m" in taken and "circle.radius_m" not in taken
    assert "hover.duration_s" not in taken
    every = parameter_constraints(trajectory_from_params, values)
    assert every["circle.radius_m"].exclusive_minimum and every["hover.duration_s"].minimum == 0.0
    assert every["trajectory"].choices == ("mission", "hover", "circle")


def test_keys_read_follow_only_the_switches_that_may_change():
    values = load_profile("default", "reference")
    runs = explore_builder(trajectory_from_params, values)
    assert set(runs.branches) == {("trajectory", "hover"), ("trajectory", "circle")}
    assert "circle.radius_m" in runs.keys_read()
    fixed = runs.keys_read(lambda switch: switch != "trajectory")
    assert "circle.radius_m" not in fixed and "mission.circle_radius_m" in fixed
    assert fixed == set(parameter_constraints(trajectory_from_params, values, explore=False))
    unexplored = explore_builder(trajectory_from_params, values, lambda switch: False)
    assert unexplored.branches == {} and unexplored.switches == ("trajectory",)


def test_constraints_come_from_valid_values_only():
    values = load_profile("default", "plant")
    values["vehicle.mass_kg"] = -1.0
    with pytest.raises(ParameterError, match="vehicle.mass_kg"):
        parameter_constraints(VehicleParams.from_params, values)


# --- upper bounds of the rates and counts -----------------------------------------------


def test_shipped_profiles_and_scenarios_keep_within_the_limits():
    for profile in ("default", "seed"):
        for scenario in scenario_names():
            sections = load_run_parameters(scenario, profile)
            for role in ("plant", "gps", "estimator", "reference", "clock"):
                check_limits(node_parameters(sections, role))


@pytest.mark.parametrize("changes, message", [
    ({"physics_rate_hz": 20000.0},
     "'physics_rate_hz' = 20000.0 must be <= 10000.0: the plant integrates at most"),
    ({"control_rate_hz": 2000.0},
     "'control_rate_hz' = 2000.0 must be <= 1000.0: a control tick is a whole number"),
    ({"gps_rate_hz": 200.0}, "'gps_rate_hz' = 200.0 must be <= 100.0: the gps samples"),
    ({"control_rate_hz": 10.0}, "'imu_rate_hz' = 100.0 must be <= 10.0"),
    ({"mission.circle_laps": 1000.0}, "'mission.circle_laps' = 1000.0 must be <= 100.0"),
    ({"circle.laps": 0.0}, "'circle.laps' = 0.0 must be > 0.0"),
    ({"vehicles": [f"/quad{i}" for i in range(33)]}, "'vehicles' names 33 vehicles, at most 32"),
])
def test_rates_and_counts_have_upper_bounds(changes, message):
    values = {**load_profile("default", "reference"), "vehicles": [""], **changes}
    with pytest.raises(ParameterError) as caught:
        check_limits(values)
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_limits_at_the_bound_pass_and_are_collected():
    values = {**load_profile("default", "plant"), "physics_rate_hz": 10000.0,
              "control_rate_hz": 10000.0, "gps_rate_hz": 10000.0}
    with collect_constraints() as found:
        check_limits(values)
    assert found["physics_rate_hz"].maximum == MAX_PHYSICS_RATE_HZ == 10000.0
    assert found["control_rate_hz"].maximum_key == "physics_rate_hz"
    assert found["gyro_rate_hz"].maximum_key == "control_rate_hz"
    assert static_bounds(found, "gyro_rate_hz") == (0.0, 10000.0)


# --- read-only keys ---------------------------------------------------------------------


@pytest.mark.parametrize("key", [
    "physics_rate_hz", "control_rate_hz", "gps_rate_hz", "imu_rate_hz", "gyro_rate_hz",
    "model", "filter", "feedback", "lockstep", "clock", "trajectory", "use_specific_force",
    "run_seed", "initial_state", "scenario.name", "scenario.duration_s", "scenario.estimator",
    "vehicles", "use_sim_time",
])
def test_structural_keys_are_read_only(key):
    assert read_only_reason(key)


@pytest.mark.parametrize("key", [
    "vehicle.mass_kg", "wind.enabled", "wind.seed", "realtime_factor", "q_diag", "method",
    "process_sigma.position_mps", "mission.circle_radius_m", "sigma_m", "offset_m",
    "open_loop_offset",
])
def test_tuning_keys_stay_writable(key):
    assert read_only_reason(key) is None


# --- unknown keys -----------------------------------------------------------------------


def test_shipped_files_hold_known_keys_only():
    for path in [config_path("default"), config_path("seed"),
                 *sorted((config_path("default").parent / "scenarios").glob("*.yaml"))]:
        check_known_keys(load_parameter_file(path), source=path.name)


def test_the_bringup_sections_of_several_vehicles_are_known():
    from quad_ros.run.plan import plan_run  # noqa: PLC0415

    check_known_keys(plan_run("mission_noisy", vehicles=3).sections)


@pytest.mark.parametrize("sections, message", [
    ({"/**": {"vehicle.mass_kgg": 0.3}},
     "unknown parameter 'vehicle.mass_kgg' in /**: did you mean 'vehicle.mass_kg'?"),
    ({"/quad2/**": {"run_sed": 1}},
     "unknown parameter 'run_sed' in /quad2/**: did you mean 'run_seed'?"),
    ({"/quad/reference": {"ofset_m": [0.0, 0.0, 0.0]}},
     "unknown parameter 'ofset_m' in /quad/reference: did you mean 'offset_m'?"),
    ({"/**/estimator": {"process_sigma.positon_mps": 0.1}},
     "did you mean 'process_sigma.position_mps'?"),
    ({"/**/gps": {"orientation_sigma_rad": 0.1}},
     "parameter 'orientation_sigma_rad' in /**/gps belongs to /**/imu"),
    ({"/**": {"model": "linear"}}, "parameter 'model' in /** belongs to /**/plant"),
    ({"/**/plnt": {"model": "linear"}},
     "unknown node section '/**/plnt': did you mean '/**/plant'?"),
    ({"/**/plant": {"xyzzy": 1}}, "unknown parameter 'xyzzy' in /**/plant: no known parameter"),
])
def test_unknown_keys_are_refused_with_the_closest_name(sections, message):
    with pytest.raises(ParameterError) as caught:
        check_known_keys(sections)
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_unknown_key_names_the_file(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("/**:\n  ros__parameters:\n    vehicle:\n      mass_kgg: 0.3\n")
    with pytest.raises(ParameterError, match=r"in /\*\* of mine.yaml: did you mean"):
        check_known_keys(load_parameter_file(path), source=path.name)


def test_shared_keys_may_be_set_per_node_and_per_vehicle():
    check_known_keys({"/**/plant": {"vehicle.mass_kg": 0.35, "model": "linear"},
                      "/quad2/**": {"initial_state": [0.0] * 12},
                      "plant": {"wind.enabled": True}})
