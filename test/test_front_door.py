"""The Python front door: ``from brm_ros import BeliefPlanner`` plans what an independent EKF replays,
refuses what it cannot mean, and reuses its roadmap."""

import numpy as np
import pytest

from brm_ros import BeliefPlanner, FailureCode, Plan, PlanningError

START = (1.0, 1.0, 0.5)
GOAL = (13.0, 7.0)


@pytest.fixture(scope="module")
def world_files(tmp_path_factory):
    """A map the repository does not contain: 15 m × 8 m, a wall with a gap, four beacons (PGM + YAML)."""
    folder = tmp_path_factory.mktemp("front_door")
    resolution = 0.05
    height, width = int(8 / resolution), int(15 / resolution)
    image = np.full((height, width), 254, np.uint8)                  # free (white)
    image[[0, -1], :] = image[:, [0, -1]] = 0                        # border walls (black)
    rows = slice(int(2.5 / resolution), height)                      # a wall at x = 7 m from y = 0 to 5.5 m
    image[height - int(5.5 / resolution):, int(7 / resolution):int(7.3 / resolution)] = 0
    del rows
    (folder / "floor.pgm").write_bytes(b"P5\n%d %d\n255\n" % (width, height) + image.tobytes())
    (folder / "floor.yaml").write_text(
        "image: floor.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (folder / "beacons.yaml").write_text(
        "beacons:\n  - {id: 3, x: 2.0, y: 6.5}\n  - {id: 5, x: 7.5, y: 7.2}\n"
        "  - {id: 8, x: 12.5, y: 6.0}\n  - {id: 9, x: 12.0, y: 1.5}\n")
    return folder / "floor.yaml", folder / "beacons.yaml"


def test_the_front_door_plan_replays_on_the_tests_own_ekf(world_files):
    """from_files' plan, re-propagated from the files and the formulas (test/reference_models.py):
    the map read with PIL, the beacons from the YAML, G, R, the readings and line of sight rebuilt."""
    import yaml

    import reference_models as ref
    from brm_ros.planning.search.plan import plan_steps

    map_yaml, beacons_yaml = world_files
    planner = BeliefPlanner.from_files(map_yaml, beacons_yaml, seed=5, samples=250, notice=None)
    query = planner.attach(START, GOAL)
    plan = planner.plan_attached(query)
    assert isinstance(plan, Plan)
    assert plan.waypoints.shape == (len(plan.nodes), 3) and plan.covariances.shape == (len(plan.nodes), 3, 3)
    np.testing.assert_allclose(plan.waypoints[0], START) and np.testing.assert_allclose(plan.waypoints[-1, :2], GOAL)
    obstacles, resolution, origin = ref.read_map_obstacles(map_yaml)
    beacons = {int(b["id"]): (float(b["x"]), float(b["y"])) for b in yaml.safe_load(open(beacons_yaml))["beacons"]}
    replay = ref.replay_trace(
        plan_steps(query, plan), planner.start_covariance, planner.world.noise, planner.world.range_model, beacons,
        lambda p, b: ref.grid_line_of_sight(obstacles, resolution, origin, p, b, tolerance=1e-6))
    np.testing.assert_allclose(replay["covariances"][-1], plan.goal_covariance, rtol=1e-9)
    assert replay["readings"] > 50 and replay["undecided"] == 0, replay
    # The path's length is the sum of its legs; σ is √tr Σxy, in metres.
    legs = np.linalg.norm(np.diff(plan.waypoints[:, :2], axis=0), axis=1)
    assert plan.length_m == pytest.approx(legs.sum(), rel=1e-12)
    assert plan.goal_sigma == pytest.approx(np.sqrt(plan.goal_covariance[0, 0] + plan.goal_covariance[1, 1]))


def test_the_front_door_refuses_what_it_cannot_mean(world_files):
    map_yaml, beacons_yaml = world_files
    planner = BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=120, notice=None)
    for start, goal in ((START, (13.0, 7.0, 0.0, 1.0, 2.0)), ((1.0, 1.0), GOAL), (START, (13.0,))):
        with pytest.raises(PlanningError) as error:
            planner.plan(start, goal)
        assert error.value.code == "INVALID_POSE"
    with pytest.raises(PlanningError) as error:
        planner.plan(START, GOAL, start_covariance=[0.1, 0.1])
    assert error.value.code == "INVALID_START_COVARIANCE"
    three = planner.plan(START, GOAL, start_covariance=[0.03, 0.02, 0.004])
    np.testing.assert_array_equal(three.covariances[0], np.diag([0.03, 0.02, 0.004]))
    # A goal with a heading is the same goal: the heading is ignored.
    np.testing.assert_array_equal(planner.plan(START, (*GOAL, 2.0)).waypoints, planner.plan(START, GOAL).waypoints)
    # search: a method name replaces only the method; anything else is refused.
    assert planner.plan(START, GOAL, search="shortest").method == "shortest"
    for search, code in (("fastest", "UNKNOWN_METHOD"), (3, "INVALID_PARAMETER")):
        with pytest.raises(PlanningError) as error:
            planner.plan(START, GOAL, search=search)
        assert error.value.code == code
    text = repr(three)
    assert len(text.splitlines()) == 1 and len(text) < 120 and "goal σ" in text, text


def test_from_files_says_when_it_compiles(world_files, monkeypatch, capsys):
    """The first run after an install compiles for seconds: from_files says so on stderr by default."""
    from brm_ros.planning.search import compiled_search

    def compiling(notice=None):
        if notice is not None:
            notice("compiling the search kernels (once per install) ...")

    monkeypatch.setattr(compiled_search, "warm_up", compiling)
    map_yaml, beacons_yaml = world_files
    BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=60)
    assert "compiling the search kernels" in capsys.readouterr().err
    BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=60, notice=None)
    assert capsys.readouterr().err == ""


def test_a_second_query_reuses_the_roadmap_and_defaults_come_from_the_params_file(world_files):
    map_yaml, beacons_yaml = world_files
    planner = BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=200)
    roadmap, transfers = planner.roadmap, planner.roadmap.transfers
    first = planner.plan(START, GOAL)
    second = planner.plan((13.0, 1.0, 3.0), (1.5, 7.0), start_covariance=np.diag([0.05, 0.05, 0.01]),
                          search="minmax")
    assert planner.roadmap is roadmap and planner.roadmap.transfers is transfers     # nothing rebuilt
    assert first.method == "brm" and second.method == "minmax"
    assert planner.roadmap.params.sampler == "medial_axis"                             # the node's default
    np.testing.assert_array_equal(first.covariances[0], np.diag([0.01, 0.01, 0.0025]))  # default_start_covariance


def test_overrides_by_short_name_and_clear_errors(world_files):
    map_yaml, beacons_yaml = world_files
    with pytest.raises(ValueError, match="unknown parameter name"):
        BeliefPlanner.from_files(map_yaml, beacons_yaml, no_such_thing=1)
    planner = BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=120, roadmap__k=6, max_range=9.0)
    assert planner.roadmap.params.k == 6 and planner.world.range_model.max_range == 9.0
    with pytest.raises(PlanningError) as error:
        planner.plan(START, (7.1, 1.0))                                                 # in the wall
    assert error.value.code is FailureCode.GOAL_OCCUPIED and error.value.code == "GOAL_OCCUPIED"
    assert not isinstance(error.value, ValueError)


def test_beacon_and_map_updates_go_through_the_planner(world_files):
    map_yaml, beacons_yaml = world_files
    planner = BeliefPlanner.from_files(map_yaml, beacons_yaml, samples=150)
    before = planner.plan(START, GOAL)
    stats = planner.update_beacons(np.vstack([planner.world.beacons, [[4.0, 1.0]]]))
    assert planner.world.beacons.shape == (5, 2) and stats.transfer_fraction < 1.0
    after = planner.plan(START, GOAL)
    assert after.goal_uncertainty <= before.goal_uncertainty + 1e-12                   # one more beacon helps
    planner.update_map(map_yaml)                                                        # same map: nothing moves
    assert planner.plan(START, GOAL).nodes == after.nodes
