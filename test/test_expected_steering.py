"""The follower's heading corrections in the plan's prediction (issue #20, item 4).

The waypoint follower corrects its heading while it drives (small turns of
zero mean, about 0.085 rad per metre in total |T|); the control-noise law
charges every turn ``turn_per_sqrt_radian² |T|`` of heading variance, so the
executed heading spreads faster than along the planner's straight edges. The
planner folds the expected corrections into its law
(``roadmap.steering_per_meter``). Checked here:

* the folded law against the formula written out below;
* the shipped value against the follower's own corrections, on random
  polylines of roadmap-like segments (simulator only, no map);
* that the steering term is what brings the prediction to the executed
  localizer's σ: test_office_experiment.py checks predicted σ / the
  localizer's σ at the goal and along the path for every method (12 runs,
  band ±5 %). Measured on 4 runs: 1.03 (brm), 1.02 (shortest), 1.01
  (minmax); without the steering term 0.99, 0.91 and 0.91, outside that band
  for two of the three methods.
"""
import numpy as np
import pytest

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.core.motion_model import ControlNoise, control_noise_std, with_expected_steering
from brm_ros.planning.schema import STEERING_PER_METER
from brm_ros.planning.planner import planning_noise
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.world import SimulatedWorld, build_simulation


def test_the_folded_law_charges_turn_noise_for_the_expected_corrections():
    noise = ControlNoise(turn_floor=1e-3, turn_per_sqrt_meter=0.01, turn_per_sqrt_radian=0.02)
    k = 0.085
    folded = with_expected_steering(noise, k)
    for rho in (0.05, 0.2, 3.0):
        # σ_T² = floor² + tpsm² ρ + tpsr² |T| with the expected |T| = k ρ of a straight drive.
        expected = 1e-3 ** 2 + 0.01 ** 2 * rho + 0.02 ** 2 * k * rho
        assert control_noise_std([rho, 0.0, 0.0], folded)[2] ** 2 == pytest.approx(expected, rel=1e-12)
        # ... which is the unfolded law of a step that turns k ρ.
        assert control_noise_std([rho, 0.0, k * rho], noise)[2] ** 2 == pytest.approx(expected, rel=1e-12)
    # A turn in place and the down/cross-range terms are untouched.
    assert control_noise_std([0.0, 0.0, 0.4], folded)[2] == control_noise_std([0.0, 0.0, 0.4], noise)[2]
    np.testing.assert_array_equal(control_noise_std([1.0, 0.0, 0.0], folded)[:2],
                                  control_noise_std([1.0, 0.0, 0.0], noise)[:2])
    assert with_expected_steering(noise, 0.0) is noise
    with pytest.raises(ValueError, match="steering_per_meter"):
        with_expected_steering(noise, -0.1)


def test_the_planner_folds_the_parameter_and_the_nodes_model_does_not():
    params = load_node_parameters("brm_planner")
    assert params["roadmap.steering_per_meter"] == STEERING_PER_METER
    tpsm, tpsr = params["motion.turn_per_sqrt_meter"], params["motion.turn_per_sqrt_radian"]
    assert planning_noise(params).turn_per_sqrt_meter == pytest.approx(np.sqrt(tpsm ** 2 + tpsr ** 2 * 0.085))
    assert planning_noise({**params, "roadmap.steering_per_meter": 0.0}).turn_per_sqrt_meter == tpsm
    # The simulator executes, and the localizer predicts with, the law as written.
    sim = sim_settings_from(load_node_parameters("brm_sim"))
    assert sim.control_noise.turn_per_sqrt_meter == tpsm


def follower_steering_per_meter(seed: int) -> tuple[float, float]:
    """Total |T| and distance of the driving periods of the shipped follower on a random polyline."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.5, 4.0, 10)                 # roadmap edges: 0.3-2.9 m on the office plans
    headings = np.cumsum(rng.uniform(-1.5, 1.5, 10))
    waypoints = np.vstack([[0.0, 0.0], np.cumsum(np.c_[lengths * np.cos(headings), lengths * np.sin(headings)],
                                                  axis=0)])
    settings = sim_settings_from({**load_node_parameters("brm_sim"), "seed": seed, "map_yaml": "",
                                  "beacons_yaml": "", "initial_pose": [0.0, 0.0, float(headings[0])]})
    simulation = build_simulation(settings, SimulatedWorld(None, None, [], np.zeros((0, 2))))
    simulation.set_path(waypoints)
    turned = driven = 0.0
    for _ in range(5000):
        step = simulation.step()
        if step.control[0] > 0:
            turned, driven = turned + abs(step.control[2]), driven + step.control[0]
        if step.arrived:
            break
    assert step.arrived
    return turned, driven


def test_the_shipped_value_is_what_the_follower_steers():
    totals = np.array([follower_steering_per_meter(seed) for seed in range(4)])
    per_run = totals[:, 0] / totals[:, 1]
    # Measured 0.069-0.085 rad/m on these polylines, 0.081-0.089 on the office plans (benchmarks/bench_steering.py).
    assert np.all((per_run > 0.05) & (per_run < 0.12)), per_run
    assert totals[:, 0].sum() / totals[:, 1].sum() == pytest.approx(STEERING_PER_METER, rel=0.2)
