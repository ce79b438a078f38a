"""brm-plan end to end: JSON contents, --trace re-propagated by a plain EKF, clear errors."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import figure_checks as figures
import reference_models as ref
from brm_ros.cli.plan import main

SMALL = ["--samples", "150", "--k", "8", "--seed", "2"]
CONFIG = Path(__file__).resolve().parent.parent / "config"


@pytest.fixture
def scenario(tmp_path):
    """Two corridors (short one without beacons) as map_server YAML + PGM and a beacon file."""
    resolution = 0.1
    height, width = 140, 300
    pixels = np.full((height, width), 254, np.uint8)             # free (white)
    pixels[[0, -1], :] = 0
    pixels[:, [0, -1]] = 0                                       # border walls (black)
    rows = slice(height - 90, height - 50)                       # y 5..9 m (image rows are top-down)
    pixels[rows, 40:260] = 0
    Image.fromarray(pixels).save(tmp_path / "map.pgm")
    (tmp_path / "map.yaml").write_text(yaml.safe_dump({
        "image": "map.pgm", "resolution": resolution, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    (tmp_path / "beacons.yaml").write_text(yaml.safe_dump({"beacons": [
        {"id": 10, "x": 8.0, "y": 12.5}, {"id": 11, "x": 15.0, "y": 12.5}, {"id": 12, "x": 22.0, "y": 12.5},
        {"id": 13, "x": 26.5, "y": 11.0}]}))
    params = yaml.safe_load(open("config/brm_planner.yaml"))
    params["brm_planner"]["ros__parameters"]["range"] = {"max_range": 6.0}    # over config/brm_model.yaml's
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    return ["--map", str(tmp_path / "map.yaml"), "--beacons", str(tmp_path / "beacons.yaml"),
            "--params", str(tmp_path / "params.yaml"), "--start", "2", "3.5", "0", "--goal", "28", "3.5"]


def _run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_has_every_field(scenario, capsys):
    out = _run_json(capsys, scenario + SMALL + ["--json", "--start-cov", "0.02", "0.02", "0.005"])
    for key in ("method", "waypoints", "covariances", "goal_covariance", "uncertainty_at_goal", "path_length_m",
                "roadmap", "timing_s", "model"):
        assert key in out
    assert out["method"] == "brm"
    waypoints = np.array(out["waypoints"])
    assert waypoints.shape[1] == 3 and len(out["covariances"]) == len(waypoints)
    np.testing.assert_allclose(waypoints[0], [2, 3.5, 0])
    np.testing.assert_allclose(waypoints[-1, :2], [28, 3.5])
    np.testing.assert_allclose(out["covariances"][0], np.diag([0.02, 0.02, 0.005]))
    assert out["goal_covariance"] == out["covariances"][-1]
    assert out["uncertainty_at_goal"] == pytest.approx(np.trace(out["goal_covariance"]))
    assert out["path_length_m"] == pytest.approx(np.sum(np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1)))
    assert set(out["roadmap"]) == {"nodes", "edges", "mean_steps_per_edge", "bridge_nodes", "components"}
    assert set(out["timing_s"]) == {"sample", "connect", "transfers", "join", "search", "total"}
    assert out["model"]["range.max_range"] == 6.0


def _argument(argv, flag):
    return argv[argv.index(flag) + 1]


OFFICE = ["--map", str(CONFIG / "maps" / "office.yaml"), "--beacons", str(CONFIG / "maps" / "office_beacons.yaml"),
          "--params", str(CONFIG / "brm_planner.yaml"), "--start", "3", "12", "0", "--goal", "37", "12",
          "--samples", "150"]


@pytest.mark.parametrize("world", ["corridors", "office"])
def test_trace_re_propagated_by_a_plain_ekf(world, scenario, capsys):
    """Every EKF step of --trace, rebuilt from the files and the formulas alone (test/reference_models.py):
    G and R = V W(u) Vᵀ from pose_before and the control, the readings at pose_after from the beacon file,
    the max range and a line of sight through the map image (walls; beacons mounted in walls), then one
    Joseph update per reading. Nothing but the poses, controls and visible ids is read from the trace."""
    argv = scenario + SMALL if world == "corridors" else OFFICE
    out = _run_json(capsys, argv + ["--json", "--trace"])
    # The model file (shared by every node), then the planner's file over it, as the CLI reads them.
    shared = yaml.safe_load(open(CONFIG / "brm_model.yaml"))["/**"]["ros__parameters"]
    params = yaml.safe_load(open(_argument(argv, "--params")))["brm_planner"]["ros__parameters"]
    noise = {**shared["motion"], **params.get("motion", {})}
    model = {**shared["range"], **params.get("range", {})}
    roadmap = params["roadmap"]
    assert out["model"]["range.max_range"] == model["max_range"]          # the CLI used the file we read
    document = yaml.safe_load(open(_argument(argv, "--beacons")))
    beacons = {entry.get("id", index): (float(entry["x"]), float(entry["y"]))
               for index, entry in enumerate(document["beacons"])}
    obstacles, resolution, origin = ref.read_map_obstacles(_argument(argv, "--map"), roadmap["occupied_min"],
                                                           roadmap["unknown_is_occupied"])

    def line_of_sight(point, beacon):
        # Exact per cell up to 1 µm: a sight line that close to a wall's corner is left undecided.
        return ref.grid_line_of_sight(obstacles, resolution, origin, point, beacon, tolerance=1e-6)

    steps = out["steps"]
    replay = ref.replay_trace(steps, out["covariances"][0], noise, model, beacons,
                              line_of_sight if model["line_of_sight"] else None)
    # The plan's covariances are the filter's at the steps that reach its waypoints, and at the goal.
    for k, (waypoint, covariance) in enumerate(zip(out["waypoints"][1:], out["covariances"][1:]), start=1):
        there = [c for step, c in zip(steps, replay["covariances"])
                 if np.hypot(*(np.array(step["pose_after"][:2]) - waypoint[:2])) < 1e-9]
        assert there, f"no step ends at waypoint {k}"
        assert any(np.abs(c - covariance).max() <= 1e-9 * np.abs(c).max() for c in there), k
    np.testing.assert_allclose(replay["covariances"][-1], out["goal_covariance"], rtol=1e-9,
                               atol=1e-12 * np.abs(out["goal_covariance"]).max())
    # The check had something to check: visibility was decided here for (nearly) every pair, readings
    # were taken, and on the office floor (beacons on every stretch) walls hid beacons within range.
    assert replay["undecided"] <= 0.001 * replay["pairs"], replay["undecided"]
    assert replay["readings"] > (len(steps) if world == "office" else 0), replay
    if world == "office":
        assert replay["blocked"] > 10, replay
    assert len(steps) > 100


def test_a_failing_comparison_does_not_sink_the_plan(scenario, capsys, monkeypatch):
    """brm-ekf at its time limit (the sequential baseline at 8,000 nodes): reported, the main plan printed."""
    from brm_ros.planning.errors import PlanningError
    from brm_ros.planning.planner import BeliefPlanner

    real_plan = BeliefPlanner.plan_attached

    def plan(self, query, start_covariance=None, search=None):
        if search == "brm-ekf":
            raise PlanningError("TIMEOUT", "no plan within max_planning_time 5 s")
        return real_plan(self, query, start_covariance, search)

    monkeypatch.setattr(BeliefPlanner, "plan_attached", plan)
    out = _run_json(capsys, scenario + SMALL + ["--json", "--compare", "shortest", "brm-ekf"])
    assert out["method"] == "brm" and len(out["waypoints"]) >= 2
    assert [entry["method"] for entry in out["comparison"]] == ["shortest", "brm-ekf"]
    assert out["comparison"][1] == {"method": "brm-ekf", "code": "TIMEOUT",
                                    "message": "no plan within max_planning_time 5 s"}
    assert main(scenario + SMALL + ["--compare", "brm-ekf"]) == 0
    table = capsys.readouterr().out
    assert "brm-ekf    failed: TIMEOUT: no plan within max_planning_time 5 s" in table
    assert table.splitlines()[1].startswith("brm ")


def test_compare_and_plot(scenario, capsys, tmp_path, monkeypatch):
    figure_path = tmp_path / "plan.png"
    saved = figures.saved_figures(monkeypatch)
    out = _run_json(capsys, scenario + SMALL + ["--json", "--trace", "--compare", "shortest",
                                                "--plot", str(figure_path)])
    assert out["comparison"][0]["method"] == "shortest"
    assert out["uncertainty_at_goal"] < out["comparison"][0]["uncertainty_at_goal"]
    assert out["path_length_m"] > out["comparison"][0]["path_length_m"]
    # What a person sees: both paths drawn through their waypoints, the main one visible on the image, and
    # the predicted 1σ / 3σ ellipses of the main plan along the path, at the filter's covariances.
    (figure, path, dpi), = saved
    assert str(path) == str(figure_path)
    image = np.asarray(Image.open(figure_path).convert("RGB"))
    ax = figure.axes[0]
    brm, shortest = np.array(out["waypoints"]), np.array(out["comparison"][0]["waypoints"])
    for waypoints, colour in ((brm, "tab:blue"), (shortest, "tab:red")):
        paths = [figures.line_data(line) for line in figures.lines_of_colour(ax, colour)
                 if len(line.get_xdata()) == len(waypoints)]
        assert any(np.allclose(data, waypoints[:, :2], rtol=0, atol=1e-9) for data in paths), colour
    beacons = [(e["x"], e["y"]) for e in yaml.safe_load(open(_argument(scenario, "--beacons")))["beacons"]]
    markers = np.array([brm[0, :2], brm[-1, :2], *beacons])        # drawn on top of the path
    along = np.concatenate([a + np.linspace(0, 1, 6)[:-1, None] * (b - a) for a, b in zip(brm[:-1, :2], brm[1:, :2])])
    along = along[np.min(np.linalg.norm(along[:, None] - markers, axis=-1), axis=1) > 0.6]
    pixels = figures.to_pixels(ax, along, dpi, image.shape[0])
    seen = [figures.colour_near(image, pixel, "tab:blue") for pixel in pixels]
    assert len(seen) > 30 and all(seen), np.flatnonzero(~np.array(seen))
    blue = np.linalg.norm(image.astype(float) - figures.rgb("tab:blue"), axis=-1) <= 40
    assert blue.mean() < 0.1                                        # the colour is the path's, not everywhere
    steps = out["steps"]
    centres = np.array([step["pose_after"][:2] for step in steps])
    covariances = np.array([step["covariance"] for step in steps])
    outlines = figures.closed_outlines(figures.lines_of_colour(ax, "tab:blue"))
    matches = [figures.ellipse_match(outline, centres, covariances) for outline in outlines]
    assert len(outlines) >= len(steps) // 5 and all(m is not None for m in matches), len(outlines)
    assert {sigma for _, sigma in matches} == {1.0, 3.0}
    drawn_at = sorted({index for index, _ in matches})
    assert drawn_at[0] < 5 and drawn_at[-1] > len(steps) - 6       # from the start to the goal


def test_text_output(scenario, capsys):
    assert main(scenario + SMALL + ["--method", "minmax", "--quiet"]) == 0
    assert "minmax" in capsys.readouterr().out


@pytest.mark.parametrize("change,message", [
    ({"--goal": ["15", "7"]}, "GOAL_OCCUPIED"),
    ({"--start": ["-3", "3", "0"]}, "START_OUTSIDE_MAP"),
    ({"--map": ["/nonexistent/map.yaml"]}, "map.yaml"),
    ({"--beacons": ["/nonexistent/b.yaml"]}, "b.yaml"),
    ({"--start-cov": ["1", "2"]}, "--start-cov"),
    ({"--start-cov": ["-1", "1", "1"]}, "INVALID_START_COVARIANCE"),
])
def test_errors_are_one_clear_line(scenario, capsys, change, message):
    argv = list(scenario)
    for flag, values in change.items():
        if flag in argv:
            i = argv.index(flag)
            count = {"--goal": 2, "--start": 3}.get(flag, 1)
            argv[i + 1:i + 1 + count] = values
        else:
            argv += [flag, *values]
    assert main(argv + SMALL) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("brm-plan: error:") and message in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_malformed_params_file(scenario, capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("brm_planner: {ros__parameters: {range: {std_offset: -1}}}")
    argv = list(scenario)
    argv[argv.index("--params") + 1] = str(bad)
    assert main(argv + SMALL) == 2
    assert "std_offset" in capsys.readouterr().err
