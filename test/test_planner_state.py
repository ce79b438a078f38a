"""The brm_planner state machine without ROS: parameters, graph lifecycle, requests, replanning."""
import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.nodes.planner import graph_keeper
from brm_ros.nodes.planner import state as pc
from brm_ros.nodes.planner.state import (GraphKeeper, PlannerState, PlanRequest, WorldInputs, arrival_times,
                                        beacons_from_flat_list, build_belief_planner, planner_settings_from)
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams

RESOLUTION = 0.1
#: A background build on a loaded CI machine (two test workers, child processes) can take tens of seconds.
BUILD_TIMEOUT = 120.0
BEACONS = np.array([[8.0, 12.5], [15.0, 12.5], [22.0, 12.5], [26.5, 11.0]])
#: Small roadmap and short beacon range: the two-corridor scenario of the planning tests.
SMALL = {"roadmap.samples": 200, "range.max_range": 6.0}
START = np.array([2.0, 3.5, 0.0])
GOAL = np.array([28.0, 3.5])
POCKET = np.array([15.0, 7.0])          # free, but sealed inside the central wall


def corridor_grid(block_south: bool = False, block_north: bool = False) -> np.ndarray:
    """30 m x 14 m at 0.1 m: a wall block (x 4..26, y 5..9) between a southern and a northern
    corridor, a sealed free pocket inside it around (15, 7), optionally a wall across a corridor."""
    def cells(metres):
        return int(round(metres / RESOLUTION))

    data = np.zeros((cells(14), cells(30)), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[cells(5):cells(9), cells(4):cells(26)] = 100
    data[cells(6.2):cells(7.8), cells(14.2):cells(15.8)] = 0
    if block_south:
        data[0:cells(5), cells(14):cells(15)] = 100
    if block_north:
        data[cells(9):, cells(14):cells(15)] = 100
    return data


def corridor_map(**blocks) -> OccupancyMap:
    return OccupancyMap(corridor_grid(**blocks), RESOLUTION, (0.0, 0.0, 0.0), "map")


def fake_planner(label: str = "") -> SimpleNamespace:
    """What the keeper and its log lines need of a BeliefPlanner."""
    return SimpleNamespace(label=label, roadmap=SimpleNamespace(node_count=0, edge_count=0))


def inputs(label: str = "") -> WorldInputs:
    return WorldInputs(corridor_map(), BEACONS, (0, 1, 2, 3), {"roadmap.samples": 1, "label": label})


class GatedBuilder:
    """A builder that blocks each build until the test releases it, recording what it built."""

    def __init__(self, fail_on: str = "") -> None:
        self.built: list = []
        self.started = threading.Semaphore(0)
        self.gate = threading.Semaphore(0)
        self.opened = threading.Event()
        self.fail_on = fail_on

    def __call__(self, world_inputs, progress):
        label = world_inputs.model.get("label", "")
        self.started.release()
        deadline = time.monotonic() + 10
        while not (self.gate.acquire(timeout=0.01) or self.opened.is_set()):
            assert time.monotonic() < deadline
        progress("sample", 0.5)
        if label == self.fail_on:
            raise ValueError(f"cannot build {label}")
        self.built.append(label)
        return fake_planner(label)

    def release(self) -> None:
        self.gate.release()

    def open(self) -> None:
        """Let every build through from now on (before closing)."""
        self.opened.set()


def close(core, builder) -> None:
    builder.open()
    core.close()


# ----------------------------------------------------------------------------- parameters
def test_the_shipped_parameters_files_repeat_every_default():
    params = load_node_parameters("brm_planner", validate=False)      # brm_model.yaml + brm_planner.yaml, raw
    expected = {key: value for key, value in pc.PLANNER_DEFAULTS.items() if key != "beacons"}
    assert set(params) == set(expected), set(params) ^ set(expected)
    for key, value in expected.items():
        assert params[key] == value and type(params[key]) is type(value), key
    planner_settings_from(params)


@pytest.mark.parametrize("changes, match", [
    ({"search.method": "astar"}, "search.method"),
    ({"search.measure": "volume"}, "measure"),
    ({"search.measure_block": "xy"}, "block"),
    ({"max_planning_time": -1.0}, "max_planning_time"),
    ({"nominal_speed": 0.0}, "nominal_speed"),
    ({"start_tolerance": -0.1}, "start_tolerance"),
    ({"replan_min_interval": math.nan}, "replan_min_interval"),
    ({"replan_on_belief": 1}, "replan_on_belief"),
    ({"default_start_covariance": [0.1, 0.1]}, "default_start_covariance"),
    ({"default_start_covariance": [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]}, "default_start_covariance"),
    ({"roadmap.samples": 0}, "roadmap.samples"),
    ({"roadmap.sampler": "grid"}, "sampler"),
    ({"roadmap.robot_radius": -0.1}, "roadmap.robot_radius"),
    ({"roadmap.occupied_min": 120}, "roadmap.occupied_min"),
    ({"motion.down_floor": -1.0}, "motion.down_floor"),
    ({"range.std_offset": 0.0}, "range"),
    ({"beacons": [1.0, 2.0, 3.0]}, "beacons"),
    ({"beacons": [1.0, math.inf]}, "beacons"),
    ({"map_topic": ""}, "map_topic"),
    ({"no_such_parameter": 1}, "no_such_parameter"),
])
def test_bad_parameters_are_rejected_with_their_name(changes, match):
    with pytest.raises(ValueError, match=match):
        planner_settings_from(changes)


def test_flat_beacon_list():
    np.testing.assert_array_equal(beacons_from_flat_list([1, 2, 3.5, 4]), [[1, 2], [3.5, 4]])
    assert beacons_from_flat_list([]).shape == (0, 2)


def test_a_rejected_parameter_change_changes_nothing():
    builder = GatedBuilder()
    core = PlannerState(SMALL, build=builder)
    before = core.params
    for changes in ({"search.method": "minmax", "nominal_speed": -1.0}, {"frame_id": "odom"},
                    {"map_topic": "/other_map"}):
        with pytest.raises(ValueError):
            core.update_parameters(changes)
        assert core.params == before and core.settings.search.method == "brm"
    close(core, builder)


def test_search_changes_apply_without_a_rebuild_and_model_changes_rebuild():
    builder = GatedBuilder()
    core = PlannerState(SMALL, build=builder)
    core.set_map(corridor_map())
    assert core.set_beacons(BEACONS) == 1
    update = core.update_parameters({"search.method": "shortest", "max_planning_time": 0.5})
    assert update.rebuild_generation is None and core.settings.search.method == "shortest"
    assert core.settings.search.max_planning_time == 0.5
    update = core.update_parameters({"roadmap.k": 6})
    assert update.rebuild_generation == 2 and update.names == ("roadmap.k",)
    assert core.update_parameters({"roadmap.k": 6}).rebuild_generation is None     # unchanged value
    for _ in range(2):
        builder.release()
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    close(core, builder)


def test_world_files_load_at_start_up_and_on_a_change(tmp_path):
    builder = GatedBuilder()
    core = PlannerState({"map_yaml": "maps/office.yaml", "beacons_yaml": "maps/office_beacons.yaml"},
                       build=builder)
    assert core.occupancy_map.width == 800 and core.occupancy_map.frame_id == "map"
    assert len(core.beacons) == 9 and core.keeper.status().requested == 1
    update = core.update_parameters({"beacons": [10.0, 10.0, 20.0, 12.0]})
    assert update.rebuild_generation == 2
    np.testing.assert_array_equal(core.beacons, [[10, 10], [20, 12]])
    with pytest.raises(ValueError, match="map_yaml"):
        core.update_parameters({"map_yaml": str(tmp_path / "missing.yaml")})
    assert core.params["map_yaml"] == "maps/office.yaml"
    with pytest.raises(ValueError, match="map_yaml"):
        PlannerState({"map_yaml": str(tmp_path / "missing.yaml")}, build=builder)
    close(core, builder)


# ----------------------------------------------------------------------------- graph lifecycle
def test_requests_during_a_build_coalesce_and_the_latest_wins():
    events = []
    builder = GatedBuilder()
    keeper = GraphKeeper(builder, on_event=events.append)
    assert keeper.request(inputs("a")) == 1
    assert builder.started.acquire(timeout=10)                  # "a" is building
    for label in ("b", "c", "d"):
        keeper.request(inputs(label))
    status = keeper.status()
    assert status.building == 1 and status.pending == 4 and status.coalesced == 2 and keeper.current is None
    builder.release()                                            # "a" completes, then "d" builds
    assert builder.started.acquire(timeout=10)
    assert keeper.current.planner.label == "a" and keeper.current.generation == 1
    builder.release()
    assert keeper.wait_until_idle(BUILD_TIMEOUT)
    assert builder.built == ["a", "d"] and keeper.current.generation == 4
    assert [e.kind for e in events if e.kind != "progress"] == ["started", "ready", "started", "ready"]
    keeper.close()


def test_a_failed_build_keeps_the_previous_graph():
    events = []
    builder = GatedBuilder(fail_on="bad")
    keeper = GraphKeeper(builder, on_event=events.append)
    keeper.request(inputs("good"))
    builder.release()
    assert keeper.wait_until_idle(BUILD_TIMEOUT)
    keeper.request(inputs("bad"))
    builder.release()
    assert keeper.wait_until_idle(BUILD_TIMEOUT)
    assert keeper.current.planner.label == "good" and "cannot build bad" in keeper.status().last_error
    assert events[-1].kind == "failed" and "keeping the previous roadmap" in events[-1].message
    keeper.close()


def test_close_abandons_a_running_build():
    builder = GatedBuilder()
    keeper = GraphKeeper(builder)
    keeper.request(inputs("a"))
    assert builder.started.acquire(timeout=10)
    closer = threading.Thread(target=keeper.close)
    closer.start()
    builder.release()
    closer.join(10)
    assert not closer.is_alive() and keeper.current is None and builder.built == []
    with pytest.raises(RuntimeError):
        keeper.request(inputs("b"))


def test_plans_are_served_from_the_last_graph_while_the_next_one_builds():
    real_build = build_belief_planner
    gate = threading.Event()

    def build(world_inputs, progress):
        if world_inputs.occupancy_map.data[20, 145] == 100:     # the map with the south corridor blocked
            assert gate.wait(20)
        return real_build(world_inputs, progress)

    core = PlannerState(SMALL, build=build)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    first = core.plan(core.service_request(GOAL, "map", START, "map"))
    assert first.ok and first.generation == 1
    assert core.set_map(corridor_map(block_south=True)) == 2
    during = core.plan(core.service_request(GOAL, "map", START, "map"))
    assert during.ok and during.generation == 1
    np.testing.assert_array_equal(during.plan.covariances, first.plan.covariances)
    gate.set()
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    after = core.plan(core.service_request(GOAL, "map", START, "map"))
    assert after.ok and after.generation == 2
    core.close()


# ----------------------------------------------------------------------------- requests
@pytest.fixture(scope="module")
def built_core():
    core = PlannerState(SMALL)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    yield core
    core.close()


def test_core_plans_equal_the_offline_planner(built_core):
    params = {**load_node_parameters("brm_planner"), **SMALL}
    world = world_from_parameters(corridor_map(), BEACONS, params)
    reference = BeliefPlanner.build(world, RoadmapParams.from_parameters(params)).plan(
        START, GOAL, np.diag([0.01, 0.01, 0.0025]))
    outcome = built_core.plan(built_core.service_request(GOAL, "map", START, "map"))
    assert outcome.ok and outcome.start_source == "default_start_covariance"
    np.testing.assert_array_equal(outcome.plan.waypoints, reference.waypoints)
    np.testing.assert_array_equal(outcome.plan.covariances, reference.covariances)
    assert outcome.diagnostic_values()["method"] == "brm"


@pytest.mark.parametrize("goal, start, code", [
    (GOAL, [-1.0, 3.5, 0.0], "START_OUTSIDE_MAP"),
    (GOAL, [10.0, 7.0, 0.0], "START_OCCUPIED"),
    ([31.0, 3.5], START, "GOAL_OUTSIDE_MAP"),
    ([10.0, 7.0], START, "GOAL_OCCUPIED"),
    (POCKET, START, "NO_VALID_PATH"),
    ([math.nan, 3.5], START, "INVALID_POSE"),
    (GOAL, [2.0, math.inf, 0.0], "INVALID_POSE"),
])
def test_unservable_requests_get_their_code(built_core, goal, start, code):
    outcome = built_core.plan(built_core.service_request(goal, "map", start, "map"))
    assert outcome.code == code and outcome.plan is None and outcome.message
    assert outcome.diagnostic_values()["code"] == code


def test_frames_other_than_the_planning_frame_are_rejected(built_core):
    for goal_frame, start_frame in (("odom", "map"), ("map", "odom")):
        outcome = built_core.plan(built_core.service_request(GOAL, goal_frame, START, start_frame))
        assert outcome.code == pc.INVALID_FRAME and "odom" in outcome.message
    assert built_core.plan(built_core.service_request(GOAL, "", START, "map")).ok    # "" = frame_id


def test_timeout():
    core = PlannerState(SMALL)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    core.update_parameters({"max_planning_time": 1e-6})
    assert core.plan(core.service_request(GOAL, "map", START, "map")).code == "TIMEOUT"
    core.close()


def test_codes_before_a_graph_exists():
    builder = GatedBuilder(fail_on="")
    core = PlannerState(SMALL, build=builder)
    request = core.service_request(GOAL, "map", START, "map")
    assert core.plan(request).code == pc.NO_MAP
    core.set_map(corridor_map())
    assert core.plan(request).code == pc.NO_BEACONS
    core.set_beacons(BEACONS)
    assert builder.started.acquire(timeout=10)
    assert core.plan(request).code == pc.ROADMAP_BUILDING
    builder.release()
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    outcome = core.plan(request)
    assert outcome.code == pc.ROADMAP_FAILED and "cannot build" in outcome.message
    close(core, builder)


def test_the_start_covariance_comes_from_a_nearby_belief(built_core):
    covariance = np.diag([0.04, 0.03, 0.01])
    built_core.set_belief([2.0, 3.5, 0.0], covariance)
    near = built_core.plan(built_core.service_request(GOAL, "map", [2.3, 3.6, 0.0], "map"))
    far = built_core.plan(built_core.service_request(GOAL, "map", [3.5, 3.5, 0.0], "map"))
    from_belief = built_core.plan(built_core.service_request(GOAL, "map", None, ""))
    assert near.start_source == "belief" and far.start_source == "default_start_covariance"
    np.testing.assert_array_equal(near.plan.covariances[0], covariance)
    np.testing.assert_array_equal(near.plan.waypoints[0], [2.3, 3.6, 0.0])
    np.testing.assert_array_equal(far.plan.covariances[0], np.diag([0.01, 0.01, 0.0025]))
    np.testing.assert_array_equal(from_belief.plan.waypoints[0], [2.0, 3.5, 0.0])
    np.testing.assert_array_equal(from_belief.start_covariance, covariance)


def test_bad_beliefs_and_worlds_are_rejected():
    builder = GatedBuilder()
    core = PlannerState(SMALL, build=builder)
    for mean, covariance in (([math.nan, 0, 0], np.eye(3)), ([0, 0, 0], -np.eye(3)),
                             ([0, 0, 0], [[1, 2, 0], [0, 1, 0], [0, 0, 1]])):
        with pytest.raises(ValueError):
            core.set_belief(mean, covariance)
    assert core.belief is None
    with pytest.raises(ValueError, match="empty"):
        core.set_beacons(np.empty((0, 2)))
    with pytest.raises(ValueError, match="INVALID_FRAME"):
        core.set_map(OccupancyMap(corridor_grid(), RESOLUTION, (0.0, 0.0, 0.0), "odom"))
    assert core.occupancy_map is None and core.beacons is None
    core.set_map(corridor_map())
    assert core.set_map(corridor_map()) is None                 # unchanged: no rebuild
    close(core, builder)


# ----------------------------------------------------------------------------- replanning
class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_replanning_decisions():
    clock = FakeClock()
    builder = GatedBuilder()
    core = PlannerState({**SMALL, "replan_min_interval": 2.0}, build=builder, clock=clock)
    assert core.on_graph_ready() is None                                  # no goal yet
    request = core.set_goal([28.0, 3.5])
    assert request.trigger == "goal" and request.start_pose is None
    core._goal_waits_for_belief = True                                    # as a NO_BELIEF plan leaves it
    waiting = core.set_belief([2.0, 3.5, 0.0], np.eye(3) * 0.01)
    assert waiting is not None and waiting.trigger == "belief"
    core._goal_waits_for_belief = False
    assert core.set_belief([2.1, 3.5, 0.0], np.eye(3) * 0.01) is None     # replan_on_belief is off
    core.update_parameters({"replan_on_belief": True})
    clock.now += 1.0
    assert core.set_belief([2.2, 3.5, 0.0], np.eye(3) * 0.01) is None     # within replan_min_interval
    clock.now += 1.5
    assert core.set_belief([2.3, 3.5, 0.0], np.eye(3) * 0.01).trigger == "belief"
    assert core.set_belief([2.4, 3.5, 0.0], np.eye(3) * 0.01) is None
    replan = core.on_graph_ready()
    np.testing.assert_array_equal(replan.goal_xy, [28.0, 3.5])
    assert replan.trigger == "roadmap"
    close(core, builder)


def test_a_goal_without_a_belief_is_planned_when_the_first_belief_arrives(built_core):
    core = PlannerState(SMALL, build=lambda world_inputs, progress: built_core.graph.planner)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    assert core.plan(core.set_goal(GOAL)).code == pc.NO_BELIEF
    request = core.set_belief(START, np.diag([0.01, 0.01, 0.0025]))
    outcome = core.plan(request)
    assert outcome.ok and outcome.trigger == "belief"
    np.testing.assert_array_equal(outcome.plan.waypoints[0], START)
    assert core.set_belief(START, np.eye(3) * 0.01) is None               # planned: not waiting any more
    assert isinstance(request, PlanRequest)
    core.close()


def test_a_swap_notice_after_the_goal_was_planned_on_that_roadmap_replans_nothing(built_core):
    """The build thread's "ready" can reach the node after a goal that came meanwhile was planned on the new
    roadmap (seen in the 1x bag replay under load): no second plan then; a newer roadmap is replanned on."""
    core = PlannerState(SMALL, build=lambda world_inputs, progress: built_core.graph.planner)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    core.set_belief(START, np.diag([0.01, 0.01, 0.0025]))
    outcome = core.plan(core.set_goal(GOAL))
    assert outcome.ok and outcome.generation is not None
    assert core.on_graph_ready(outcome.generation) is None             # this goal already used that roadmap
    assert core.on_graph_ready(outcome.generation + 1).trigger == "roadmap"
    core.plan(core.set_goal(GOAL + [0.0, 1.0]))
    core.set_goal(GOAL)                                                  # a new goal, not planned yet
    assert core.on_graph_ready(outcome.generation).trigger == "roadmap"
    core.close()


def test_a_goal_in_another_frame_is_not_kept(built_core):
    builder = GatedBuilder()
    core = PlannerState(SMALL, build=builder)
    assert core.plan(core.set_goal(GOAL, "odom")).code == pc.INVALID_FRAME
    assert core.goal is None
    close(core, builder)


def test_arrival_times():
    waypoints = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.9], [3.0, 4.0, -0.9], [3.0, 10.0, math.pi / 2]])
    np.testing.assert_allclose(arrival_times(waypoints, 0.5), [0.0, 10.0, 10.0, 22.0])
    with_turns = arrival_times(waypoints, 0.5, nominal_turn_rate=0.3)
    np.testing.assert_allclose(np.diff(with_turns), [10.0 + 3.0, 6.0, 12.0 + abs(math.pi / 2 + 0.9) / 0.3])
    assert arrival_times(waypoints[:1], 1.0).tolist() == [0.0]
    wrapped = arrival_times(np.array([[0, 0, 3.1], [0, 0, -3.1]]), 1.0, nominal_turn_rate=1.0)
    assert wrapped[-1] == pytest.approx(2 * math.pi - 6.2)


def test_replanning_when_the_belief_leaves_the_plan_or_periodically(built_core):
    """Gates against the active plan's prediction, and a period, each trigger a belief replan."""
    clock = FakeClock()
    core = PlannerState({**SMALL, "replan_min_interval": 0.5, "replan_gate": 13.8,
                        "replan_covariance_ratio": 4.0}, build=lambda world_inputs, progress: built_core.graph.planner,
                       clock=clock)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    start_covariance = np.diag([0.01, 0.01, 0.0025])
    core.set_belief(START, start_covariance)
    outcome = core.plan(core.set_goal(GOAL))
    assert outcome.code == pc.OK
    plan = outcome.plan
    clock.now += 1.0
    # On the plan, with the predicted covariance: no replan.
    on_plan = plan.waypoints[1]
    assert core.set_belief(on_plan, plan.covariances[1]) is None
    assert core.last_deviation.mahalanobis2 < 1e-6
    # Far off the path relative to the prediction: replan.
    off_plan = on_plan + np.array([0.0, 40.0, 0.0])
    request = core.set_belief(off_plan, plan.covariances[1])
    assert core.last_deviation.mahalanobis2 > 13.8
    assert request is not None and request.trigger == "belief"
    # Rate limit, then: on the path but ten times more uncertain than predicted: replan.
    assert core.set_belief(off_plan, plan.covariances[1]) is None
    clock.now += 1.0
    assert core.set_belief(on_plan, 10 * plan.covariances[1]).trigger == "belief"
    # Periodic replanning, with both gates off.
    core.update_parameters({"replan_gate": 0.0, "replan_covariance_ratio": 0.0, "replan_period": 5.0})
    clock.now += 1.0
    assert core.set_belief(on_plan, 10 * plan.covariances[1]) is None
    clock.now += 5.0
    assert core.set_belief(on_plan, plan.covariances[1]).trigger == "belief"
    core.close()


def test_map_and_beacon_changes_update_the_graph_incrementally_to_the_full_build(monkeypatch):
    """The node's persistent graph takes incremental updates; they equal a full rebuild bit for bit."""
    updates = []                         # what each incremental update recomputed (UpdateStats)

    def recording(update):
        def wrapper(*args, **kwargs):
            roadmap, stats = update(*args, **kwargs)
            updates.append(stats)
            return roadmap, stats
        return wrapper

    monkeypatch.setattr(graph_keeper, "update_map", recording(graph_keeper.update_map))
    monkeypatch.setattr(graph_keeper, "update_beacons", recording(graph_keeper.update_beacons))
    core = PlannerState(SMALL)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    first = core.keeper.current
    core.set_map(corridor_map(block_south=True))
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    moved = BEACONS.copy()
    moved[1] += [1.0, 0.0]
    core.set_beacons(moved)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    graph = core.keeper.current
    assert graph.generation > first.generation
    # From scratch on the final inputs, at the node density of the first build
    # (kept fixed across updates, so a changed free area changes the node count).
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    world = world_from_parameters(graph.inputs.occupancy_map, graph.inputs.beacons, graph.inputs.model,
                                  beacon_ids=graph.inputs.beacon_ids)
    reference = build_roadmap(world, RoadmapParams.from_parameters(graph.inputs.model),
                              density=first.planner.roadmap.density)
    incremental = graph.planner.roadmap
    for name in ("nodes", "edge_source", "edge_target", "edge_length", "transfers"):
        np.testing.assert_array_equal(getattr(incremental, name), getattr(reference, name), err_msg=name)
    # And it was cheaper than a full build: both changes went through an incremental update, which reused
    # most transfers (counted, not timed: benchmarks/bench_incremental.py has the times).
    assert [stats.kind for stats in updates] == ["map", "beacons"], updates
    for stats in updates:
        assert not stats.full_rebuild, stats
        assert 0 < stats.transfers_recomputed < 0.5 * stats.edge_count, stats
    core.close()


def test_a_map_received_with_float32_resolution_is_the_same_map():
    """/map carries the resolution as float32: 0.05 from a file and 0.05000000074505806 on the wire."""
    core = PlannerState(SMALL, build=lambda world_inputs, progress: fake_planner())
    grid = corridor_grid()
    assert core.set_map(OccupancyMap(grid, 0.1, (0.0, 0.0, 0.0), "map")) is None   # no beacons yet
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(BUILD_TIMEOUT)
    wire = float(np.float32(0.1))
    assert wire != 0.1
    assert core.set_map(OccupancyMap(grid, wire, (0.0, 0.0, 0.0), "map")) is None  # unchanged: no rebuild
    assert core.set_map(OccupancyMap(grid, 0.1001, (0.0, 0.0, 0.0), "map")) is not None
    core.close()


def test_search_constraints_reach_the_plan(built_core):
    """search.max_collision_probability (and the exact-search options) are node parameters."""
    built_core.update_parameters({"search.max_collision_probability": 0.2})
    try:
        outcome = built_core.plan(built_core.service_request(GOAL, "map", START, "map"))
        assert outcome.ok and outcome.plan.max_collision_probability == 0.2
        with pytest.raises(ValueError, match="max_collision_probability"):
            built_core.update_parameters({"search.max_collision_probability": 0.0})
    finally:
        built_core.update_parameters({"search.max_collision_probability": 1.0})
