"""Execute a plan without ROS: simulated robot + EKF localizer in closed loop.

The same loop the ``brm_sim`` and ``brm_localizer`` nodes run over topics,
here in one process (the pattern of ``test/test_localizer_consistency.py``):

1. the true start is drawn from the start belief N(μ0, Σ0);
2. every control period the waypoint follower steers on the localizer's
   belief (``steer_on="belief"``: the robot goes where it *thinks* the path
   is, so a lost robot ends away from the goal), the robot executes the
   command with noise drawn from the planner's control-noise law, and the
   odometry (the commanded increment) is fed to the EKF;
3. every visible beacon returns one noisy range, fused by the EKF (gated);
4. the run ends when the follower believes it has reached the last waypoint
   (or after ``max_steps``), or, with wall contact on (``faults``), when the
   true robot hits an obstacle (``collided``).

Faults (:mod:`brm_ros.sim.faults`, optional) draw from the seed's fourth
stream; without them every run is what it was.

The result is the *true* error at the goal: distance from the true final
position to the goal, and the localisation error (true minus believed
position) there. Defaults make one control period one planner EKF step
(``speed × control_period = step_length = 0.2 m``), so the executed filter
sees the readings the planner predicted.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import LineOfSight, RangeModel
from brm_ros.localization.ekf_localizer import DEFAULT_GATE, EkfLocalizer
from brm_ros.localization.fusion import StreamFusion
from brm_ros.sim.controller import FollowerParameters
from brm_ros.localization.nlos import NlosModel
from brm_ros.sim.faults import FaultParameters, fault_generator
from brm_ros.sim.simulation import Simulation, sample_initial_pose, seeded_generators

#: Follower used by the experiments: 1 m/s, 0.2 s period → 0.2 m per step (the planner's step).
EXPERIMENT_FOLLOWER = FollowerParameters(speed=1.0, max_turn_rate=1.0, waypoint_tolerance=0.1,
                                         heading_tolerance=0.05)
EXPERIMENT_CONTROL_PERIOD = 0.2


@dataclass(frozen=True)
class Execution:
    """One closed-loop run of a plan.

    Attributes
    ----------
    goal : ndarray, shape (2,)
    true_poses, believed_poses : ndarray, shape (T + 1, 3)
        Ground truth and the localizer's mean, start included.
    covariances : ndarray, shape (T + 1, 3, 3) or None
        The localizer's covariance after every step (``keep_covariances``).
    final_covariance : ndarray, shape (3, 3)
    arrived : bool
        The follower reached the last waypoint (by its belief) within ``max_steps``.
    steps : int
    ranges_applied, ranges_rejected : int
        Readings fused / rejected by the gate.
    collided : bool
        The true robot hit an obstacle (wall contact on).
    """

    goal: np.ndarray
    true_poses: np.ndarray
    believed_poses: np.ndarray
    covariances: Optional[np.ndarray]
    final_covariance: np.ndarray
    arrived: bool
    steps: int
    ranges_applied: int
    ranges_rejected: int
    collided: bool = False

    @property
    def goal_error(self) -> float:
        """True position error at the goal: |true final position - goal| (m)."""
        return float(np.hypot(*(self.true_poses[-1, :2] - self.goal)))

    @property
    def localization_error(self) -> float:
        """|true - believed| position at the end of the run (m)."""
        return float(np.hypot(*(self.true_poses[-1, :2] - self.believed_poses[-1, :2])))

    @property
    def predicted_position_std(self) -> float:
        """sqrt(tr Σ_xy) of the localizer at the end (m): what the filter thinks its error is."""
        return float(np.sqrt(np.trace(self.final_covariance[:2, :2])))


def execute_plan(waypoints, start_pose, start_covariance, beacons, control_noise: ControlNoise,
                 range_model: RangeModel, seed, line_of_sight: Optional[LineOfSight] = None,
                 follower: FollowerParameters = EXPERIMENT_FOLLOWER,
                 control_period: float = EXPERIMENT_CONTROL_PERIOD, max_steps: Optional[int] = None,
                 gate: float = DEFAULT_GATE, keep_covariances: bool = False,
                 localizer_class: type = EkfLocalizer, faults: Optional[FaultParameters] = None,
                 wall_count=None, touches=None, nlos: Optional[NlosModel] = None) -> Execution:
    """Simulate and localise along a plan's waypoints; return the true outcome.

    Parameters
    ----------
    waypoints : array_like, shape (K, 2) or (K, 3)
        The plan's waypoints, start first (the start itself is skipped by the
        follower when the robot is already within tolerance of it).
    start_pose : array_like, shape (3,)
        Mean of the start belief; also the localizer's initial mean.
    start_covariance : array_like, shape (3, 3)
        Σ0: the true start is drawn from N(start_pose, Σ0) (diagonal used).
    beacons : array_like, shape (B, 2)
    control_noise, range_model
        The models (the planner's: the simulated robot *is* the planner's model).
    seed : int or numpy.random.SeedSequence
        One seed for the run; split into start, motion and range streams.
    line_of_sight : callable, optional
        Walls blocking the radio (:func:`brm_ros.sim.uwb.grid_line_of_sight`).
    follower, control_period
        Waypoint follower; the defaults make one period one 0.2 m planner step.
    max_steps : int, optional
        Safety cap on control periods (default: 4 × the path's 0.2 m steps + 2,000).
    gate : float
        The localizer's NIS gate.
    keep_covariances : bool
        Also return the covariance after every step.
    localizer_class : type
        :class:`EkfLocalizer` (default) or a subclass of it (e.g. the
        NLOS-aware one).
    faults : FaultParameters, optional
        Simulated faults (:mod:`brm_ros.sim.faults`); with ``wall_count``
        (NLOS) and ``touches`` (wall contact) on the world's map.
    nlos : NlosModel, optional
        NLOS-aware localizer (an :class:`EkfLocalizer` with ``wall_count``).

    Returns
    -------
    Execution
    """
    waypoints = np.asarray(waypoints, float)
    start_pose = np.asarray(start_pose, float).reshape(3)
    start_covariance = np.asarray(start_covariance, float).reshape(3, 3)
    beacons = np.asarray(beacons, float).reshape(-1, 2)
    if isinstance(seed, np.random.SeedSequence):
        seed = seed_int(seed)
    initial_rng, motion_rng, range_rng = seeded_generators(int(seed))
    true_start = sample_initial_pose(start_pose, np.diag(start_covariance), initial_rng)
    fault_kwargs = {}
    if faults is not None and faults.active:
        fault_kwargs = {"faults": faults, "fault_rng": fault_generator(int(seed)), "wall_count": wall_count,
                        "touches": touches}
    simulation = Simulation(true_start, control_noise, range_model, beacons, follower, control_period,
                            motion_rng, range_rng, line_of_sight=line_of_sight, steer_on="belief", **fault_kwargs)
    simulation.set_path(waypoints[:, :2])
    if nlos is not None:
        localizer = EkfLocalizer(start_pose, start_covariance, control_noise, range_model, gate, nlos=nlos,
                                 wall_count=wall_count)
    else:
        localizer = localizer_class(start_pose, start_covariance, control_noise, range_model, gate)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    if max_steps is None:
        length = float(np.sum(np.hypot(*np.diff(waypoints[:, :2], axis=0).T))) if len(waypoints) > 1 else 0.0
        max_steps = int(4 * length / max(follower.speed * control_period, 1e-9)) + 2000
    true_poses, believed = [true_start], [localizer.mean]
    covariances = [localizer.covariance] if keep_covariances else None
    arrived = bool(simulation.follower.arrived)
    steps = 0
    collided = False
    while not arrived and not collided and steps < max_steps:
        step = simulation.step(localizer.mean)
        collided = bool(step.collided)
        steps += 1
        fusion.on_sweep(step.time, step.odometry_pose, *step.readings)
        true_poses.append(step.true_pose)
        believed.append(localizer.mean)
        if keep_covariances:
            covariances.append(localizer.covariance)
        arrived = bool(step.arrived)
    goal = waypoints[-1, :2].copy()
    counters = fusion.counters
    return Execution(goal, np.array(true_poses), np.array(believed),
                     None if covariances is None else np.array(covariances), localizer.covariance,
                     arrived, steps, counters.ranges_applied, counters.ranges_rejected, collided)


def trial_seed(experiment_seed: int, *index: int) -> np.random.SeedSequence:
    """The seed of one trial (and of its sub-runs): a function of (experiment seed, indices) only.

    Independent of the executor, the worker count and the order trials run in.
    """
    return np.random.SeedSequence(int(experiment_seed), spawn_key=tuple(int(i) for i in index))


def seed_int(sequence: np.random.SeedSequence) -> int:
    """A 31-bit integer from a seed sequence (for APIs that take an int seed)."""
    return int(sequence.generate_state(1, np.uint32)[0] >> 1)


__all__ = ["EXPERIMENT_CONTROL_PERIOD", "EXPERIMENT_FOLLOWER", "Execution", "execute_plan", "seed_int",
           "trial_seed"]
