"""The closed-loop demo: planner, simulator and localizer nodes in one process reach the goal.

The figure is checked for what a reader sees: the plan, ellipses, goal and
final error at their map coordinates (through the axes transform, down to the
rendered pixels), and σ(s) curves equal to the numbers the run produced.
"""
import numpy as np
import pytest
from PIL import Image

import figure_checks as figures
from brm_ros.cli.demo import MAPS
from brm_ros.demo.closed_loop import demo_figure, plot_demo, run_demo, summary_table
from brm_ros.demo.figures import ellipse_indices, find_artist
from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.plotting import METHOD_COLOURS

SPACING_M = 4.0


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


@pytest.fixture(scope="module")
def rendered(short_run):
    """The demo figure, drawn, and its pixels (RGB, row 0 at the top)."""
    import matplotlib.pyplot as plt

    _, results = short_run
    figure = demo_figure(results, MAPS / "office.yaml", MAPS / "office_beacons.yaml", spacing_m=SPACING_M)
    figure.canvas.draw()
    pixels = np.asarray(figure.canvas.buffer_rgba())[..., :3]
    yield figure, pixels
    plt.close(figure)


def test_loop_reaches_the_goal_and_the_belief_tracks_the_truth(short_run):
    _, (result,) = short_run
    assert result.arrived
    assert result.final_goal_error < 0.3                       # the follower's tolerance is 0.1 m
    np.testing.assert_allclose(result.plan_poses[-1, :2], [9.0, 22.4])
    # The localizer's own covariance accounts for its error (3σ, per axis, at the end).
    sigma = np.sqrt(np.diag(result.belief_covariance[-1])[:2])
    assert np.all(np.abs(result.truth[-1, :2] - result.belief[-1, :2]) < 3 * sigma + 1e-3)
    assert len(result.truth) == len(result.belief) == len(result.targets) > 50
    # The follower's target only moves forward and ends past the last waypoint.
    assert np.all(np.diff(result.targets) >= 0) and result.targets[-1] == len(result.plan_poses)


def test_step_profile_is_the_published_plan(short_run):
    _, (result,) = short_run
    profile = result.profile
    assert profile is not None, "the node's plan steps were not recovered"
    # On arrival at each waypoint it holds the covariance the node published on ~/plan_covariance.
    np.testing.assert_allclose(profile.covariances[profile.index_at(profile.waypoint_s)], result.plan_covariances,
                               rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(profile.waypoint_s[-1], result.length_m)


def pixels_of(ax, points, image):
    """(row, col) of data points in the figure as rendered on its canvas (at the figure's dpi)."""
    return figures.to_pixels(ax, points, ax.figure.dpi, image.shape[0])


def test_map_panel_draws_plan_goal_final_error_at_their_coordinates(short_run, rendered):
    _, (result,) = short_run
    figure, pixels = rendered
    plan = find_artist(figure, "brm:plan")
    ax = plan.axes
    np.testing.assert_allclose(plan.get_xydata(), result.plan_poses[:, :2])
    assert plan.get_transform() == ax.transData
    # The final true position: a crimson dot in the rendered image, joined to the final belief.
    final_true, final_belief = result.truth[-1, :2], result.belief[-1, :2]
    assert figures.colour_near(pixels, pixels_of(ax, final_true, pixels)[0], "crimson", radius=3)
    np.testing.assert_allclose(find_artist(figure, "brm:final_error").get_xydata(), [final_true, final_belief])
    # The goal star (gold) is drawn at the goal.
    assert figures.colour_near(pixels, pixels_of(ax, [9.0, 22.4], pixels)[0], "gold", radius=6)
    # The route: the method's colour at (or next to) the middle of most legs.
    middles = 0.5 * (result.plan_poses[1:, :2] + result.plan_poses[:-1, :2])
    hits = [figures.colour_near(pixels, pixel, METHOD_COLOURS["brm"], radius=3) for pixel in pixels_of(ax, middles, pixels)]
    assert np.mean(hits) >= 0.8, hits


def test_ellipses_are_the_predicted_one_sigma_every_few_metres(short_run, rendered):
    _, (result,) = short_run
    figure, _ = rendered
    profile = result.profile
    indices = ellipse_indices(profile, SPACING_M)
    # Marks every SPACING_M metres along the plan: one ellipse per mark, first at the start, last at the goal.
    assert profile.s[indices[0]] == 0.0 and profile.s[indices[-1]] == pytest.approx(profile.length)
    assert np.all(np.diff(profile.s[indices]) <= SPACING_M + 0.2 + 1e-9)
    assert len(indices) >= int(profile.length // SPACING_M)
    ax = find_artist(figure, "brm:plan").axes
    for index in indices:
        outline = find_artist(figure, f"brm:ellipse:{index}")
        assert outline is not None and outline.axes is ax and outline.get_transform() == ax.transData
        points = outline.get_xydata()
        offset = points - profile.positions[index]
        # Every point of the outline is at Mahalanobis distance 1 from the predicted mean position.
        distance = np.einsum("ni,ij,nj->n", offset, np.linalg.inv(profile.covariances[index][:2, :2]), offset)
        np.testing.assert_allclose(distance, 1.0, rtol=1e-6)


def test_sigma_panel_shows_the_run(short_run, rendered):
    _, (result,) = short_run
    figure, _ = rendered
    predicted = find_artist(figure, "brm:predicted")
    np.testing.assert_allclose(predicted.get_xdata(), result.profile.s)
    np.testing.assert_allclose(predicted.get_ydata(), result.profile.sigma)
    # It ends at the predicted goal σ the node published.
    assert predicted.get_ydata()[-1] == pytest.approx(result.predicted_goal_sigma, rel=1e-4)
    error, localizer = find_artist(figure, "brm:error"), find_artist(figure, "brm:localizer")
    assert error.get_xdata()[0] == 0.0 and error.get_xdata()[-1] == pytest.approx(result.length_m)
    # Its last values are the run's final |true − believed| and the localizer's final σ.
    assert error.get_ydata()[-1] == pytest.approx(np.linalg.norm(result.truth[-1, :2] - result.belief[-1, :2]))
    assert localizer.get_ydata()[-1] == pytest.approx(np.sqrt(np.trace(result.belief_covariance[-1][:2, :2])))
    # Every plotted error is |true − believed| of one of the run's states.
    errors = np.linalg.norm(result.truth[:, :2] - result.belief[:, :2], axis=1)
    assert np.all(np.min(np.abs(error.get_ydata()[:, None] - errors[None, :]), axis=1) < 1e-12)


def test_figure_table_and_bag_are_written(short_run, monkeypatch):
    out, results = short_run
    (result,) = results
    figure_path = out / "figure.png"
    saved = figures.saved_figures(monkeypatch)
    plot_demo(figure_path, results, MAPS / "office.yaml", MAPS / "office_beacons.yaml", spacing_m=SPACING_M)
    # In the saved PNG, the map panel: the true path drawn where the robot went (solid, the method's
    # colour), the plan through its waypoints, the EKF estimate, and only 1σ ellipses of the predicted
    # covariance, one at each mark every SPACING_M metres along the plan.
    (figure, path, dpi), = saved
    image = np.asarray(Image.open(figure_path).convert("RGB"))
    ax = figure.axes[0]
    colour = METHOD_COLOURS["brm"]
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
    # The true path is ~3 px wide; the dotted estimate drawn over it may cover the middle pixel.
    seen = np.array([figures.colour_near(image, pixel, colour, radius=2) for pixel in pixels])
    assert len(seen) > 10 and seen.mean() > 0.95, np.flatnonzero(~seen)
    profile = result.profile
    matches = [figures.ellipse_match(outline, profile.positions, profile.covariances)
               for outline in figures.closed_outlines(lines)]
    assert matches and all(m is not None for m in matches)
    assert sorted(matches) == [(int(k), 1.0) for k in ellipse_indices(profile, SPACING_M)]
    table = summary_table(results)
    assert "brm" in table and f"{result.predicted_goal_sigma:.3f}" in table
    assert f"{result.final_localizer_sigma:.3f}" in table
    from brm_ros.bag import BagReader
    reader = BagReader(results[0].bag)
    counts = {topic.name: topic.message_count for topic in reader.topics}
    for topic in ("/map", "/beacons", "/odom", "/uwb/range", "/belief", "/brm_planner/plan"):
        assert counts.get(topic, 0) > 0, topic
