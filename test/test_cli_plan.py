"""brm-plan end to end: JSON contents, --trace re-propagated by a plain EKF, clear errors."""
import json

import numpy as np
import pytest
import yaml
from PIL import Image

from brm_ros.cli.plan import main
from brm_ros.core.motion_model import ControlNoise, motion_jacobians, process_noise

SMALL = ["--samples", "150", "--k", "8", "--seed", "2"]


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
    assert set(out["roadmap"]) == {"nodes", "edges", "mean_steps_per_edge"}
    assert set(out["timing_s"]) == {"sample", "connect", "transfers", "search", "total"}
    assert out["model"]["range.max_range"] == 6.0


def test_trace_re_propagated_by_a_plain_ekf(scenario, capsys):
    out = _run_json(capsys, scenario + SMALL + ["--json", "--trace"])
    noise = ControlNoise(**{k.split(".")[1]: v for k, v in out["model"].items() if k.startswith("motion.")})
    covariance = np.array(out["covariances"][0])
    arrivals = []
    steps = out["steps"]
    for i, step in enumerate(steps):
        pose, control = np.array(step["pose_before"]), np.array(step["control"])
        G, _ = motion_jacobians(pose, control)     # rebuilt from the pose and control, not read back
        np.testing.assert_allclose(process_noise(pose, control, noise), step["R"], rtol=1e-12, atol=1e-18)
        covariance = np.linalg.inv(np.linalg.inv(G @ covariance @ G.T + np.array(step["R"])) + np.array(step["M"]))
        if i + 1 == len(steps) or steps[i + 1]["leg"] != step["leg"]:
            arrivals.append(covariance)
    np.testing.assert_allclose(arrivals, out["covariances"][1:], rtol=1e-9)
    assert any(step["visible_beacons"] for step in steps)
    assert set().union(*(step["visible_beacons"] for step in steps)) <= {10, 11, 12, 13}


def test_compare_and_plot(scenario, capsys, tmp_path):
    figure = tmp_path / "plan.png"
    out = _run_json(capsys, scenario + SMALL + ["--json", "--compare", "shortest", "--plot", str(figure)])
    assert out["comparison"][0]["method"] == "shortest"
    assert out["uncertainty_at_goal"] < out["comparison"][0]["uncertainty_at_goal"]
    assert out["path_length_m"] > out["comparison"][0]["path_length_m"]
    image = Image.open(figure)
    assert image.size[0] > 500 and len(np.unique(np.asarray(image.convert("RGB")).reshape(-1, 3), axis=0)) > 10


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
