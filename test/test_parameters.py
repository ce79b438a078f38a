"""The parameter schema: one declaration per parameter, used by the nodes, the files, the CLI and the docs.

Independent truths: the shipped YAML files as YAML reads them, the planning /
core / simulation / localization dataclasses and tuples, and what ROS itself
reports for the declared parameters (``describe_parameters``, ``set_parameters``).
"""
from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context
from rclpy.parameter import Parameter as RosParameter

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.parameters.files import load_parameters
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.localization.settings import localizer_settings_from
from brm_ros.nodes.planner.settings import planner_settings_from
from brm_ros.localization.schema import LOCALIZER
from brm_ros.localization import schema as localizer_schema
from brm_ros.nodes.schemas import node_schemas
from brm_ros.planning import schema as planner_schema
from brm_ros.sim import schema as sim_schema

NODE_SCHEMAS = node_schemas()
from brm_ros.parameters import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, MODEL_SECTIONS, STRING, Parameter, covariance_from_list
from brm_ros.planning.schema import PLANNER
from brm_ros.sim.schema import SIM
from brm_ros.nodes.parameter_docs import parameters_markdown
from brm_ros.sim.settings import config_directory, sim_settings_from

REPO = Path(__file__).resolve().parent.parent
CONFIG = config_directory()
MODEL_NAMES = {p.name for section in MODEL_SECTIONS for p in section.parameters}
#: Parameters rclpy declares on every node by itself.
ROS_BUILT_INS = {"use_sim_time", "start_type_description_service"}
ROS_TYPES = {BOOL: ParameterType.PARAMETER_BOOL, INTEGER: ParameterType.PARAMETER_INTEGER,
             DOUBLE: ParameterType.PARAMETER_DOUBLE, STRING: ParameterType.PARAMETER_STRING,
             DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE_ARRAY}


def raw_section(path: Path, key: str) -> dict:
    """A section of a params file as YAML reads it, flattened to dotted names (no code of ours)."""
    document = yaml.safe_load(path.read_text())
    flat = {}

    def walk(tree, prefix=""):
        for name, value in tree.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{name}.")
            else:
                flat[f"{prefix}{name}"] = value
    walk(document[key]["ros__parameters"])
    return flat


def same_typed(value, default) -> bool:
    if isinstance(default, list):
        return (isinstance(value, list) and len(value) == len(default)
                and all(type(v) is type(d) and v == d for v, d in zip(value, default)))
    return type(value) is type(default) and value == default


# ----------------------------------------------------------------------------- schema <-> files <-> docs
def test_the_model_file_holds_exactly_the_model_for_every_node():
    document = yaml.safe_load((CONFIG / "brm_model.yaml").read_text())
    assert list(document) == ["/**"]                         # the wildcard: every node
    model = raw_section(CONFIG / "brm_model.yaml", "/**")
    assert set(model) == MODEL_NAMES, set(model) ^ MODEL_NAMES
    for name, value in model.items():
        assert same_typed(value, PLANNER[name].default), (name, value)


@pytest.mark.parametrize("schema", list(NODE_SCHEMAS.values()), ids=list(NODE_SCHEMAS))
def test_each_node_file_holds_exactly_its_own_parameters_at_their_defaults(schema):
    path = CONFIG / schema.params_file
    assert list(yaml.safe_load(path.read_text())) == [schema.node]
    values = raw_section(path, schema.node)
    own = {p.name for p in schema if p.name not in MODEL_NAMES and p.in_file}
    assert set(values) == own, set(values) ^ own
    for name, value in values.items():
        assert same_typed(value, schema[name].default), (name, value, schema[name].default)


def test_the_generated_parameter_tables_are_up_to_date():
    committed = (REPO / "doc" / "parameters.md").read_text(encoding="utf-8")
    assert committed == parameters_markdown(), "run tools/parameter_tables.py"
    check = subprocess.run([sys.executable, str(REPO / "tools" / "parameter_tables.py"), "--check"],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    for schema in NODE_SCHEMAS.values():
        for parameter in schema:
            assert f"| `{parameter.name}` | {parameter.type} |" in committed, parameter.name


def test_a_stale_table_is_reported(tmp_path):
    stale = tmp_path / "parameters.md"
    stale.write_text("# Parameters\n")
    check = subprocess.run([sys.executable, str(REPO / "tools" / "parameter_tables.py"), "--check",
                            "--output", str(stale)], capture_output=True, text=True)
    assert check.returncode == 1 and "out of date" in check.stderr


# ----------------------------------------------------------------------------- schema <-> code defaults
def test_the_model_sections_are_the_core_dataclasses():
    for prefix, cls in (("motion", ControlNoise), ("range", RangeModel)):
        instance = cls()
        for f in fields(cls):
            assert PLANNER[f"{prefix}.{f.name}"].default == getattr(instance, f.name)
        assert {n for n in MODEL_NAMES if n.startswith(prefix + ".")} == {f"{prefix}.{f.name}" for f in fields(cls)}


def test_the_choices_are_the_planning_and_simulation_tuples():
    from brm_ros.planning.search.measures import BLOCKS, MEASURES
    from brm_ros.planning.roadmap.sampling import DEFAULT_TILE_SIZE, SAMPLERS
    from brm_ros.planning.search.dispatch import METHODS
    from brm_ros.sim.simulation import STEER_SOURCES

    assert PLANNER["roadmap.sampler"].choices == SAMPLERS
    assert PLANNER["search.method"].choices == METHODS
    assert PLANNER["search.measure"].choices == MEASURES
    assert PLANNER["search.measure_block"].choices == BLOCKS
    assert SIM["steer_on"].choices == STEER_SOURCES
    assert PLANNER["roadmap.tile_size"].default == DEFAULT_TILE_SIZE


def test_a_dataclass_field_is_declared_or_excluded_on_purpose():
    """The planning sections take their defaults from the dataclasses; a field added there is not silently
    missing from the schema (nor a declaration left without its field)."""
    from dataclasses import dataclass as make_dataclass

    from brm_ros.parameters.spec import dataclass_parameters

    @make_dataclass
    class Settings:
        count: int = 3
        scale: float = 0.5
        name: str = "a"
        on: bool = True

    declared = {"count": ("", {"low": 1}, "c"), "scale": ("m", {}, "s"), "name": ("", {"choices": ("a", "b")}, "n")}
    parameters = dataclass_parameters(Settings, {**declared, "on": ("", {}, "o")})
    assert [(p.name, p.type, p.default) for p in parameters] == [
        ("count", INTEGER, 3), ("scale", DOUBLE, 0.5), ("name", STRING, "a"), ("on", BOOL, True)]
    assert dataclass_parameters(Settings, declared, exclude=("on",))[1].unit == "m"
    with pytest.raises(RuntimeError, match="on"):
        dataclass_parameters(Settings, declared)                              # a field nobody declared
    with pytest.raises(RuntimeError, match="ghost"):
        dataclass_parameters(Settings, {**declared, "on": ("", {}, "o"), "ghost": ("", {}, "g")})


def _just_outside(parameter):
    """Values the declaration refuses: just past each bound, an unknown choice."""
    if parameter.choices:
        return ["no-such-choice"]
    step = 1 if parameter.type == INTEGER else 1e-9
    values = []
    if parameter.low is not None:
        values.append(parameter.low if parameter.low_open else parameter.low - step)
    if parameter.high is not None:
        values.append(parameter.high if parameter.high_open else parameter.high + step)
    return values


@pytest.mark.parametrize("section", ["roadmap", "search"])
def test_what_the_schema_refuses_the_dataclass_refuses_too(section):
    """The bounds are declared twice (the dataclass checks values from the Python API; the declaration builds
    the ROS descriptors): every value past a declared bound is refused by both."""
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
    from brm_ros.planning.search.search_params import SearchParams
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    from brm_ros.planning.world.planning_world import PlanningWorld

    from brm_ros.core.motion_model import ControlNoise, with_expected_steering
    from brm_ros.core.nlos import NlosModel

    grid = OccupancyMap(np.zeros((10, 10), np.int8), 0.1, (0.0, 0.0, 0.0))
    # The planner's parameters that are no dataclass field go where planner.world_from_parameters puts them.
    prediction = {"steering_per_meter": lambda value: with_expected_steering(ControlNoise(), value),
                  "nlos_bias_per_wall": lambda value: NlosModel(bias_per_wall=value),
                  "nlos_std_per_wall": lambda value: NlosModel(std_per_wall=value)}

    def build_roadmap_part(name, value):
        if name in prediction:
            return prediction[name](value)
        if name in _field_names(RoadmapParams):
            return RoadmapParams(**{name: value})
        return PlanningWorld(grid, np.zeros((0, 2)), **{name: value})

    build = {"roadmap": build_roadmap_part, "search": lambda name, value: SearchParams(**{name: value})}[section]
    checked = 0
    for parameter in PLANNER:
        if not parameter.name.startswith(section + "."):
            continue
        name = parameter.name[len(section) + 1:]
        for value in _just_outside(parameter):
            with pytest.raises(ValueError):
                parameter.check(value)
            with pytest.raises(ValueError):
                build(name, value)
            checked += 1
    assert checked >= 8


def _field_names(cls):
    return {f.name for f in fields(cls)}


def test_node_defaults_are_the_component_defaults():
    from brm_ros.localization.ekf_localizer import EkfLocalizer
    from brm_ros.localization.fusion import StreamFusion
    from brm_ros.sim.controller import FollowerParameters
    import inspect

    assert inspect.signature(EkfLocalizer).parameters["gate"].default == LOCALIZER["gate"].default
    assert inspect.signature(StreamFusion).parameters["max_pending"].default == LOCALIZER["max_pending"].default
    follower = FollowerParameters()
    for f in fields(FollowerParameters):
        assert SIM[f"controller.{f.name}"].default == getattr(follower, f.name)
    # The start the simulator draws from is the belief the planner assumes and the localizer starts with.
    assert (SIM["initial_pose_variance"].default == PLANNER["default_start_covariance"].default
            == LOCALIZER["initial_covariance"].default)
    assert SIM["initial_pose"].default == LOCALIZER["initial_pose"].default


# ----------------------------------------------------------------------------- one validation
@pytest.mark.parametrize("parameter, value, expected", [
    (Parameter("x", DOUBLE, 1.0, "d", low=0.0), 2, 2.0),                   # int for a double
    (Parameter("x", INTEGER, 1, "d", low=0), 3.0, 3),                       # integral float for an int
    (Parameter("x", DOUBLE, 1.0, "d", low=0.0), 0.0, 0.0),                  # closed bound
    (Parameter("x", DOUBLE_ARRAY, [1.0], "d", lengths=(1, 3)), (1, 2, 3), [1.0, 2.0, 3.0]),
    (Parameter("x", STRING, "a", "d", choices=("a", "b")), "b", "b"),
])
def test_a_parameter_accepts_and_canonicalises(parameter, value, expected):
    got = parameter.check(value)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("parameter, value, match", [
    (Parameter("x", DOUBLE, 1.0, "d", low=0.0, low_open=True), 0.0, "x: must be > 0"),
    (Parameter("x", DOUBLE, 0.5, "d", high=1.0), 1.5, "x: must be <= 1"),
    (Parameter("x", DOUBLE, 1.0, "d"), math.nan, "x: must be finite"),
    (Parameter("x", DOUBLE, 1.0, "d"), True, "x: expected a number"),
    (Parameter("x", INTEGER, 1, "d"), 1.5, "x: expected an integer"),
    (Parameter("x", BOOL, True, "d"), 1, "x: expected true or false"),
    (Parameter("x", STRING, "a", "d", choices=("a", "b")), "c", "x: expected one of a, b"),
    (Parameter("x", STRING, "a", "d", nonempty=True), "", "x: must not be empty"),
    (Parameter("x", DOUBLE_ARRAY, [1.0], "d", lengths=(1,)), [1.0, 2.0], "x: expected 1 numbers"),
    (Parameter("x", DOUBLE_ARRAY, [], "d", pairs=True), [1.0], "x: expected pairs"),
    (Parameter("x", DOUBLE_ARRAY, [1.0, 1.0, 1.0], "d", lengths=(3,), covariance=True), [1.0, -1.0, 1.0], "x"),
])
def test_a_parameter_refuses_with_its_name(parameter, value, match):
    with pytest.raises(ValueError, match=match):
        parameter.check(value)


def test_a_bad_default_is_caught_where_it_is_declared():
    with pytest.raises(ValueError, match="x: must be >= 0"):
        Parameter("x", DOUBLE, -1.0, "d", low=0.0)


def test_one_covariance_parser_for_the_three_covariance_parameters():
    np.testing.assert_array_equal(covariance_from_list([1.0, 2.0, 3.0], "c"), np.diag([1.0, 2.0, 3.0]))
    full = [2.0, 0.5, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.1]
    np.testing.assert_array_equal(covariance_from_list(full, "c"), np.reshape(full, (3, 3)))
    for values, match in (([1.0, 2.0], "c: expected 3 variances or 9 numbers"), ([1.0, -1.0, 1.0], "c:"),
                          ([1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "c: covariance is not symmetric")):
        with pytest.raises(ValueError, match=match):
            covariance_from_list(values, "c")
    not_psd = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]          # eigenvalues 3, -1, 1
    assert np.min(np.linalg.eigvalsh(np.reshape(not_psd, (3, 3)))) < 0
    for settings_from, name in ((planner_settings_from, "default_start_covariance"),
                                (localizer_settings_from, "initial_covariance")):
        with pytest.raises(ValueError, match=name):
            settings_from({name: not_psd})
        np.testing.assert_array_equal(getattr(settings_from({name: full}), name), np.reshape(full, (3, 3)))
    with pytest.raises(ValueError, match="initial_pose_variance"):
        sim_settings_from({"initial_pose_variance": [0.1, -0.1, 0.0]})


# ----------------------------------------------------------------------------- files without ROS
def test_load_parameters_merges_the_wildcard_and_the_node_section(tmp_path):
    path = tmp_path / "both.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"range": {"max_range": 7.0, "std_slope": 0.02}}},
                                    "brm_sim": {"ros__parameters": {"range": {"max_range": 8.0}}}}))
    assert load_parameters(path, "brm_sim") == {"range.max_range": 8.0, "range.std_slope": 0.02}
    assert load_parameters(path, "brm_localizer") == {"range.max_range": 7.0, "range.std_slope": 0.02}


def test_load_node_parameters_reads_the_model_then_the_node_file(tmp_path):
    model = tmp_path / "model.yaml"
    model.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"range": {"max_range": 7.0},
                                                                "motion": {"down_floor": 0.001}}}}))
    node = tmp_path / "planner.yaml"
    node.write_text(yaml.safe_dump({"brm_planner": {"ros__parameters": {"range": {"max_range": 6}}}}))
    params = load_node_parameters("brm_planner", node, model)
    assert params == {"range.max_range": 6.0, "motion.down_floor": 0.001}
    assert type(params["range.max_range"]) is float                 # checked and canonical
    node.write_text(yaml.safe_dump({"brm_planner": {"ros__parameters": {"roadmap": {"sampels": 5}}}}))
    with pytest.raises(ValueError, match="roadmap.sampels"):
        load_node_parameters("brm_planner", node, model)
    shipped = load_node_parameters("brm_localizer")
    assert {k: v for k, v in shipped.items() if k in MODEL_NAMES} == load_parameters(CONFIG / "brm_model.yaml",
                                                                                     "brm_localizer")


def test_brm_plan_reads_the_model_file(tmp_path, monkeypatch):
    from brm_ros.cli import plan

    model = tmp_path / "model.yaml"
    model.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"range": {"max_range": 5.5}}}}))
    seen = {}

    def stop(world, roadmap_params, search, progress, **_):
        seen["max_range"] = world.range_model.max_range
        raise ValueError("stop here")

    monkeypatch.setattr(plan.BeliefPlanner, "build", stop)
    assert plan.main(["--model", str(model), "--quiet"]) == 2
    assert seen["max_range"] == 5.5
    assert plan.main(["--samples", "0", "--quiet"]) == 2            # a flag is checked as the node checks it


# ----------------------------------------------------------------------------- ROS: declaration and run-time changes
@pytest.fixture
def context(ros_context):
    """conftest's private rclpy Context, under a shorter name."""
    return ros_context


NODE_OVERRIDES = {
    "brm_planner": {},
    "brm_sim": {"step_mode": True, "map_yaml": "", "beacons_yaml": ""},
    "brm_localizer": {},
}


def make_node(name: str, context, **overrides):
    from brm_ros.nodes.localizer_node import LocalizerNode
    from brm_ros.nodes.planner.node import PlannerNode
    from brm_ros.nodes.sim_node import SimNode

    cls = {"brm_planner": PlannerNode, "brm_sim": SimNode, "brm_localizer": LocalizerNode}[name]
    values = {**NODE_OVERRIDES[name], **overrides}
    return cls(context=context, parameter_overrides=[RosParameter(k, value=v) for k, v in values.items()])


@pytest.mark.parametrize("name", list(NODE_SCHEMAS))
def test_a_node_declares_exactly_its_schema_with_descriptors(name, context):
    schema = NODE_SCHEMAS[name]
    node = make_node(name, context)
    try:
        declared = set(node.list_parameters([], 0).names) - ROS_BUILT_INS
        assert declared == set(schema.names), declared ^ set(schema.names)
        for parameter, described in zip(schema, node.describe_parameters(list(schema.names))):
            assert described.read_only == parameter.read_only, parameter.name
            assert parameter.description in described.description, parameter.name
            assert described.additional_constraints == parameter.range_text(), parameter.name
            if parameter.default == []:                             # no element type: dynamically typed
                assert described.dynamic_typing
            else:
                assert described.type == ROS_TYPES[parameter.type], parameter.name
    finally:
        node.destroy_node()


def test_a_parameter_added_once_is_declared_validated_and_documented(context, monkeypatch):
    extra = Parameter("test_extra_margin", DOUBLE, 0.25, "a parameter that exists only in this test", "m",
                      low=0.0)
    for owner, name in ((planner_schema, "PLANNER"), (sim_schema, "SIM"), (localizer_schema, "LOCALIZER")):
        schema = getattr(owner, name)                   # added once, where the node's schema is declared
        monkeypatch.setattr(owner, name, schema.with_parameter(schema.sections[-1].key, extra))
    # Validation, in every node's settings function and the file loader.
    for settings_from in (planner_settings_from, sim_settings_from, localizer_settings_from):
        settings_from({"test_extra_margin": 1})
        with pytest.raises(ValueError, match="test_extra_margin: must be >= 0"):
            settings_from({"test_extra_margin": -1.0})
    # Documentation.
    assert "| `test_extra_margin` | double | `0.25` | m | ≥ 0 |" in parameters_markdown()
    # Declaration, with its descriptor, and a run-time change applied or refused.
    node = make_node("brm_localizer", context, test_extra_margin=0.5)
    try:
        assert node.get_parameter("test_extra_margin").value == 0.5
        described = node.describe_parameters(["test_extra_margin"])[0]
        assert described.type == ParameterType.PARAMETER_DOUBLE and described.description.startswith("[m] a param")
        refused = node.set_parameters([RosParameter("test_extra_margin", value=-2.0)])[0]
        assert not refused.successful and "test_extra_margin" in refused.reason
        assert node.set_parameters([RosParameter("test_extra_margin", value=3)])[0].successful
        assert node.get_parameter("test_extra_margin").value == 3.0
    finally:
        node.destroy_node()


def another_value(parameter: Parameter):
    """A valid value different from the default."""
    default = parameter.check(parameter.default)
    if parameter.type == BOOL:
        return not default
    if parameter.type == STRING:
        return next(c for c in parameter.choices if c != default) if parameter.choices else default + "x"
    if parameter.type == INTEGER:
        return default + 1
    if parameter.type == DOUBLE:
        value = default * 1.5 if default else 0.5
        return value if parameter.high is None or value <= parameter.high else default / 2
    if parameter.covariance:
        return [2.0 * v for v in default]
    if parameter.pairs:
        return [1.0, 2.0]
    return [v + 1.0 for v in default]


def invalid_value(parameter: Parameter):
    """A value of the right ROS type that the schema refuses, or None."""
    if parameter.choices:
        return "no_such_choice"
    if parameter.type == INTEGER and parameter.low is not None:
        return int(parameter.low) - 1
    if parameter.type == DOUBLE and parameter.low is not None:
        return float(parameter.low) - (0.0 if parameter.low_open else 1.0)
    if parameter.type == DOUBLE_ARRAY and parameter.lengths:
        return [1.0] * (max(parameter.lengths) + 1)
    if parameter.pairs:
        return [1.0, 2.0, 3.0]
    return None


def same(live, value) -> bool:
    """Equal, numbers to round-off (a live object may hold a float computed from the value)."""
    if isinstance(value, (str, bool)):
        return live == value and type(live) is type(value)
    return bool(np.allclose(np.asarray(live, dtype=float), np.asarray(value, dtype=float), rtol=1e-12, atol=0))


def as_plain(value):
    return list(value) if not isinstance(value, (str, bool, int, float)) else value


#: World sources of the planner: applied by loading files (test_planner_state covers them).
WORLD_SOURCES = {"map_yaml", "beacons_yaml", "beacons"}


@pytest.mark.parametrize("name", list(NODE_SCHEMAS))
def test_every_run_time_change_is_applied_or_refused_with_a_reason(name, context):
    schema = NODE_SCHEMAS[name]
    node = make_node(name, context)
    try:
        for parameter in schema:
            if name == "brm_planner" and parameter.name in WORLD_SOURCES:
                continue
            before = as_plain(node.get_parameter(parameter.name).value)
            value = another_value(parameter)
            result = node.set_parameters([RosParameter(parameter.name, value=value)])[0]
            if parameter.read_only:
                assert not result.successful and "read-only" in result.reason, parameter.name
                assert as_plain(node.get_parameter(parameter.name).value) == before
                continue
            assert result.successful, (parameter.name, result.reason)
            assert as_plain(node.get_parameter(parameter.name).value) == value, parameter.name
            assert same(live_value(node, parameter.name), value), parameter.name
            bad = invalid_value(parameter)
            if bad is not None:
                refused = node.set_parameters([RosParameter(parameter.name, value=bad)])[0]
                assert not refused.successful and parameter.name in refused.reason, (parameter.name, refused.reason)
                assert as_plain(node.get_parameter(parameter.name).value) == value
                assert same(live_value(node, parameter.name), value), parameter.name
    finally:
        node.destroy_node()


def live_value(node, name: str):
    """The value the running node uses (its settings or its live objects), as plain Python."""
    if node.get_name() == "brm_planner":
        settings = node.state.settings
        if name.startswith("search."):
            return getattr(settings.search, name[len("search."):])
        if name == "max_planning_time":
            return settings.search.max_planning_time
        if name == "default_start_covariance":
            return list(np.diag(settings.default_start_covariance))
        if name.startswith(("motion.", "range.", "roadmap.")):
            return node.state.params[name]
        return getattr(settings, name)
    settings = node.settings
    if node.get_name() == "brm_sim":
        simulation = node.simulation
        objects = {"controller.": simulation.follower.parameters, "motion.": simulation.robot.noise,
                   "range.": simulation.range_model}
        if name == "steer_on":
            return simulation.steer_on
    else:
        localizer = node.localizer
        objects = {"motion.": localizer.control_noise, "range.": localizer.range_model}
        live = {"gate": localizer.gate, "skip_stationary": node.fusion.skip_stationary,
                "max_pending": node.fusion.max_pending}
        if name in live:
            return live[name]
    for prefix, target in objects.items():
        if name.startswith(prefix):
            return getattr(target, name[len(prefix):])
    return getattr(settings, name)


def test_the_simulator_applies_steering_and_speed_changes(context):
    node = make_node("brm_sim", context, step_mode=False)
    try:
        assert node._belief_subscription is None
        period = node._timer.timer_period_ns
        assert node.set_parameters([RosParameter("real_time_factor", value=4.0)])[0].successful
        assert node._timer.timer_period_ns == pytest.approx(period / 4, rel=1e-9)
        assert node.set_parameters([RosParameter("steer_on", value="belief")])[0].successful
        assert node.simulation.steer_on == "belief" and node._belief_subscription.topic_name == "/belief"
    finally:
        node.destroy_node()


def test_an_integer_for_a_double_is_accepted_at_start_up_and_at_run_time(context):
    node = make_node("brm_sim", context, **{"controller.speed": 1})
    try:
        assert node.get_parameter("controller.speed").value == 1.0
        assert node.describe_parameters(["controller.speed"])[0].type == ParameterType.PARAMETER_DOUBLE
        assert node.simulation.follower.parameters.speed == 1.0
        assert node.set_parameters([RosParameter("range.max_range", value=9)])[0].successful
        assert node.simulation.range_model.max_range == 9.0
        wrong = node.set_parameters([RosParameter("range.max_range", value="far")])[0]
        assert not wrong.successful and wrong.reason
    finally:
        node.destroy_node()
    with pytest.raises(ValueError, match="controller.speed: wrong type"):
        make_node("brm_sim", context, **{"controller.speed": "fast"})


def test_one_model_file_reaches_all_three_nodes_through_ros(tmp_path):
    model = tmp_path / "model.yaml"
    model.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"range": {"max_range": 7.5},
                                                                "motion": {"turn_floor": 0.0002}}}}))
    planner_file = tmp_path / "planner.yaml"
    planner_file.write_text(yaml.safe_dump({"brm_planner": {"ros__parameters": {"range": {"max_range": 6.5}}}}))
    context = Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(model),
                                      "--params-file", str(planner_file)])
    nodes = []
    try:
        for name in NODE_SCHEMAS:
            nodes.append(make_node(name, context))
        planner, sim, localizer = nodes
        assert planner.state.params["range.max_range"] == 6.5            # the node file wins over the model file
        assert sim.settings.range_model.max_range == 7.5 == localizer.settings.range_model.max_range
        for node in nodes:
            assert node.get_parameter("motion.turn_floor").value == 0.0002
        assert load_node_parameters("brm_planner", planner_file, model)["range.max_range"] == 6.5
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)


def test_the_fast_yaml_loader_reads_every_shipped_file_as_the_python_loader_does():
    """safe_load_yaml (libyaml's parser where PyYAML has it) gives the pure-Python safe_load's documents."""
    from brm_ros.parameters.files import safe_load_yaml
    shipped = sorted(Path(__file__).resolve().parents[1].joinpath("config").rglob("*.yaml"))
    assert len(shipped) >= 7
    for path in shipped:
        text = path.read_text()
        assert safe_load_yaml(text) == yaml.load(text, Loader=yaml.SafeLoader), path
    tricky = "a: 1e-3\nb: .inf\nc: 0x10\nd: ~\ne: [1, 2.5, 'x']\nf: {g: yes, h: '007'}\n"
    assert safe_load_yaml(tricky) == yaml.load(tricky, Loader=yaml.SafeLoader)
