"""Stream fusion: ranges wait for the odometry of their time; unknown beacons are ignored once."""
import numpy as np
import pytest

from brm_ros.core.motion_model import ControlNoise, motion
from brm_ros.core.range_model import RangeModel
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.fusion import StreamFusion

BEACONS = np.array([[5.0, 0.0], [0.0, 5.0]])
START = np.array([0.0, 0.0, 0.0])
SIGMA = np.diag([0.01, 0.01, 0.0025])


def make_fusion(**kwargs):
    warnings = []
    fusion = StreamFusion(EkfLocalizer(START, SIGMA, ControlNoise(), RangeModel()), warn=warnings.append,
                          **kwargs)
    fusion.set_beacons(BEACONS)
    return fusion, warnings


def reference(steps):
    """The same sequence applied directly, predict then update, in time order."""
    localizer = EkfLocalizer(START, SIGMA, ControlNoise(), RangeModel())
    for kind, value in steps:
        if kind == "predict":
            localizer.predict(value)
        else:
            localizer.update_range(BEACONS[value[0]], value[1])
    return localizer


def test_range_waits_for_the_odometry_of_its_time_whatever_the_arrival_order():
    u = np.array([0.1, 0.0, 0.05])
    pose1 = motion(START, u)
    in_order, _ = make_fusion()
    in_order.on_odometry(0.0, START)
    in_order.on_odometry(0.1, pose1)
    in_order.on_range(0.1, 0, 4.95)
    early, _ = make_fusion()
    early.on_odometry(0.0, START)
    assert not early.on_range(0.1, 0, 4.95)        # taken at 0.1 s: must wait for the odometry of 0.1 s
    assert early.pending == 1
    assert early.on_odometry(0.1, pose1)
    assert early.pending == 0
    expected = reference([("predict", u), ("update", (0, 4.95))])
    for fusion in (in_order, early):
        np.testing.assert_allclose(fusion.localizer.mean, expected.mean, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fusion.localizer.covariance, expected.covariance, rtol=0, atol=1e-15)
        assert fusion.belief_stamp == 0.1


def test_waiting_readings_apply_in_stamp_order_up_to_each_odometry():
    fusion, _ = make_fusion()
    fusion.on_odometry(0.0, START)
    fusion.on_range(0.3, 1, 5.1)
    fusion.on_range(0.2, 0, 4.9)
    u = np.array([0.05, 0.0, 0.0])
    pose = START
    fusion.on_odometry(0.2, pose := motion(pose, u))
    assert fusion.pending == 1 and fusion.counters.ranges_applied == 1
    fusion.on_odometry(0.3, motion(pose, u))
    assert fusion.pending == 0 and fusion.counters.ranges_applied == 2
    expected = reference([("predict", u), ("update", (0, 4.9)), ("predict", u), ("update", (1, 5.1))])
    np.testing.assert_allclose(fusion.localizer.mean, expected.mean, atol=1e-15)


def test_unknown_beacons_are_ignored_with_one_warning_each():
    fusion, warnings = make_fusion()
    fusion.on_odometry(0.0, START)
    before = fusion.localizer.mean
    for _ in range(3):
        assert not fusion.on_range(0.0, 7, 3.0)
    assert fusion.counters.ranges_ignored == 3
    assert len(warnings) == 1 and "unknown beacon 7" in warnings[0]
    np.testing.assert_array_equal(fusion.localizer.mean, before)
    # Beacons appear: the id becomes known.
    fusion.set_beacons(np.vstack([BEACONS] + [[10.0, 10.0]] * 6))
    assert fusion.on_range(0.0, 7, np.hypot(10, 10) + 0.2)


def test_no_beacon_table_yet_ignores_readings_with_one_warning():
    fusion = StreamFusion(EkfLocalizer(START, SIGMA, ControlNoise(), RangeModel()),
                          warn=(warnings := []).append)
    fusion.on_odometry(0.0, START)
    fusion.on_range(0.0, 0, 5.0)
    fusion.on_range(0.0, 1, 5.0)
    assert fusion.counters.ranges_ignored == 2 and len(warnings) == 1


def test_stationary_odometry_skips_prediction_unless_asked():
    for skip, predictions in ((True, 0), (False, 3)):
        fusion, _ = make_fusion(skip_stationary=skip)
        for k in range(4):
            fusion.on_odometry(0.1 * k, START)
        assert fusion.counters.predictions == predictions


def test_odometry_going_back_in_time_restarts_increments():
    fusion, warnings = make_fusion()
    fusion.on_odometry(5.0, START)
    fusion.on_odometry(1.0, np.array([100.0, 0.0, 0.0]))   # a restarted source
    assert fusion.counters.predictions == 0 and "back in time" in warnings[0]
    fusion.on_odometry(1.1, np.array([100.1, 0.0, 0.0]))
    np.testing.assert_allclose(fusion.localizer.mean, [0.1, 0.0, 0.0], atol=1e-12)


def test_pending_readings_are_bounded():
    fusion, warnings = make_fusion(max_pending=3)
    for k in range(5):
        fusion.on_range(float(k), 0, 5.0)                 # no odometry at all yet
    assert fusion.pending == 3 and fusion.counters.ranges_ignored == 2 and len(warnings) == 1


def test_reset_replaces_the_belief():
    fusion, _ = make_fusion()
    fusion.reset([1.0, 2.0, 3.0], np.eye(3) * 0.5, stamp=4.0)
    np.testing.assert_array_equal(fusion.localizer.mean, [1.0, 2.0, 3.0])
    assert fusion.belief_stamp == 4.0
    with pytest.raises(ValueError, match="covariance"):
        fusion.reset([0.0, 0.0, 0.0], -np.eye(3))
