"""The closed-loop demo: planner, simulator and localizer nodes in one process reach the goal."""
import numpy as np
import pytest
from PIL import Image

import figure_checks as figures
from brm_ros.cli.demo import MAPS
from brm_ros.demo.closed_loop import plot_demo, run_demo, summary_table
from brm_ros.planning.beacons import load_beacons_yaml


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    # A short leg of the office map: lobby to the north corridor (beacons all the way).
    results = run_demo(goal=(9.0, 22.4), methods=("brm",), seed=3, out_dir=out, record_bag=True,
                       max_sim_time_s=120.0,
                       planner_overrides={"map_yaml": str(MAPS / "office.yaml"),
                                          "beacons_yaml": str(MAPS / "office_beacons.yaml"),
                                          "roadmap.samples": 250},
                       say=lambda text: None)
    return out, results


def test_loop_reaches_the_goal_and_the_belief_tracks_the_truth(short_run):
    _, (result,) = short_run
    assert result.arrived
    assert result.final_goal_error < 0.3                       # the follower's tolerance is 0.1 m
    np.testing.assert_allclose(result.plan_poses[-1, :2], [9.0, 22.4])
    # The localizer's own covariance accounts for its error (3σ, per axis, at the end).
    sigma = np.sqrt(np.diag(result.belief_covariance[-1])[:2])
    assert np.all(np.abs(result.truth[-1, :2] - result.belief[-1, :2]) < 3 * sigma + 1e-3)
    assert len(result.truth) == len(result.belief) > 50


def test_figure_table_and_bag_are_written(short_run, monkeypatch):
    out, results = short_run
    (result,) = results
    figure_path = out / "figure.png"
    saved = figures.saved_figures(monkeypatch)
    plot_demo(figure_path, results, MAPS / "office.yaml", MAPS / "office_beacons.yaml")
    # What a person sees: the true path drawn where the robot went (solid, the method's colour, on the
    # image), the plan through its waypoints, the EKF estimate, and a 1σ and a 3σ ellipse of the predicted
    # covariance at every waypoint of the plan.
    (figure, path, dpi), = saved
    image = np.asarray(Image.open(figure_path).convert("RGB"))
    ax = figure.axes[0]
    colour = "tab:blue"
    lines = figures.lines_of_colour(ax, colour)
    data = [figures.line_data(line) for line in lines]
    assert any(d.shape == result.truth[:, :2].shape and np.array_equal(d, result.truth[:, :2]) for d in data)
    assert any(d.shape == result.plan_poses[:, :2].shape and np.array_equal(d, result.plan_poses[:, :2])
               for d in data)
    belief = [figures.line_data(line) for line in figures.lines_of_colour(ax, "k")]
    assert any(d.shape == result.belief[:, :2].shape and np.array_equal(d, result.belief[:, :2]) for d in belief)
    _, beacons = load_beacons_yaml(MAPS / "office_beacons.yaml")
    truth = result.truth[::5, :2]
    far = np.min(np.linalg.norm(truth[:, None] - np.vstack([beacons, result.plan_poses[[0, -1], :2]]), axis=-1),
                 axis=1) > 0.6
    pixels = figures.to_pixels(ax, truth[far], dpi, image.shape[0])
    seen = np.array([figures.colour_near(image, pixel, colour) for pixel in pixels])
    assert len(seen) > 10 and seen.mean() > 0.95, np.flatnonzero(~seen)    # the dotted estimate may cross it
    matches = [figures.ellipse_match(outline, result.plan_poses, result.plan_covariances)
               for outline in figures.closed_outlines(lines)]
    assert matches and all(m is not None for m in matches)
    assert sorted(matches) == [(k, sigma) for k in range(len(result.plan_poses)) for sigma in (1.0, 3.0)]
    assert "brm" in summary_table(results)
    from brm_ros.bag import BagReader
    reader = BagReader(results[0].bag)
    counts = {topic.name: topic.message_count for topic in reader.topics}
    for topic in ("/map", "/beacons", "/odom", "/uwb/range", "/belief", "/brm_planner/plan"):
        assert counts.get(topic, 0) > 0, topic
