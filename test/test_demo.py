"""The closed-loop demo: planner, simulator and localizer nodes in one process reach the goal."""
import numpy as np
import pytest
from PIL import Image

from brm_ros.cli.demo import MAPS
from brm_ros.demo.closed_loop import plot_demo, run_demo, summary_table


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


def test_figure_table_and_bag_are_written(short_run):
    out, results = short_run
    figure = out / "figure.png"
    plot_demo(figure, results, MAPS / "office.yaml", MAPS / "office_beacons.yaml")
    image = np.asarray(Image.open(figure).convert("RGB"))
    assert image.shape[0] > 400 and len(np.unique(image.reshape(-1, 3), axis=0)) > 20
    assert "brm" in summary_table(results)
    from brm_ros.bag import BagReader
    reader = BagReader(results[0].bag)
    counts = {topic.name: topic.message_count for topic in reader.topics}
    for topic in ("/map", "/beacons", "/odom", "/uwb/range", "/belief", "/brm_planner/plan"):
        assert counts.get(topic, 0) > 0, topic
