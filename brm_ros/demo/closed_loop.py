"""The closed-loop demo: planner, simulated robot and EKF localizer as ROS 2 nodes in one process.

For each planning method (BRM first, then the PRM shortest path for
comparison) on the same persistent roadmap:

1. a fresh localizer publishes its initial belief;
2. the goal is sent on ``/goal_pose`` (as RViz's "2D Goal Pose" does); the
   planner plans from its current belief and latches the plan on
   ``/brm_planner/plan`` (with ``~/plan_covariance`` for the prediction);
3. a fresh simulator (same seed, so both methods face the same noise
   streams) picks up the latched plan and drives it, stepped one control
   period at a time while the executor delivers odometry and ranges to the
   localizer, until the robot arrives or the simulated time runs out.

Everything stays inside this process and on loopback DDS.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from .prediction import (AlongPath, PredictedProfile, Trace, along_path, position_sigma, predicted_profile,
                         targets_from_follower_indices, waypoint_profile)

#: Topics recorded into the demo's bag.
RECORDED_TOPICS = ["/map", "/beacons", "/goal_pose", "/odom", "/uwb/range", "/ground_truth", "/belief",
                   "/brm_planner/plan", "/brm_planner/plan_covariance", "/brm_planner/goal_belief",
                   "/diagnostics", "/clock"]


@dataclass
class RunResult:
    """One executed plan.

    Attributes
    ----------
    method : str
    plan_poses : ndarray, shape (K, 3)
    plan_covariances : ndarray, shape (K, 3, 3)
        Predicted covariance on arrival at each waypoint.
    plan_uncertainty : ndarray, shape (K,)
    truth : ndarray, shape (T, 3)
        Ground-truth poses, one per control period.
    belief : ndarray, shape (T, 3)
        Localizer means at the same periods.
    belief_covariance : ndarray, shape (T, 3, 3)
    arrived : bool
    sim_time_s : float
    wall_time_s : float
    planning_s : float
        Service round trip of the plan request.
    bag : str, optional
        The recorded bag of this run.
    targets : ndarray of int, shape (T,)
        Waypoint the follower steers to from each state (K once arrived).
    profile : PredictedProfile, optional
        The plan's prediction after every EKF step (from the planner node's
        plan, re-attached on its roadmap); None when it could not be recovered.
    """

    method: str
    plan_poses: np.ndarray
    plan_covariances: np.ndarray
    plan_uncertainty: np.ndarray
    truth: np.ndarray
    belief: np.ndarray
    belief_covariance: np.ndarray
    arrived: bool
    sim_time_s: float
    wall_time_s: float
    planning_s: float
    bag: Optional[str] = None
    targets: Optional[np.ndarray] = None
    profile: Optional[PredictedProfile] = None

    @property
    def trace(self) -> Trace:
        """The run as a :class:`~brm_ros.demo.prediction.Trace`."""
        targets = self.targets if self.targets is not None else np.zeros(len(self.truth), int)
        return Trace(self.truth, self.belief, self.belief_covariance, targets)

    @property
    def prediction(self) -> PredictedProfile:
        """:attr:`profile`, or the coarse one from the waypoints when it is missing."""
        return self.profile if self.profile is not None else waypoint_profile(self.plan_poses,
                                                                              self.plan_covariances)

    @property
    def final_localizer_sigma(self) -> float:
        """The localizer's own sqrt(tr Σ_xy) at the end (m)."""
        return float(position_sigma(self.belief_covariance[-1]))

    @property
    def length_m(self) -> float:
        """Length of the plan's polyline (m)."""
        return float(np.sum(np.linalg.norm(np.diff(self.plan_poses[:, :2], axis=0), axis=1)))

    def along_path(self, spacing_m: float = 0.1) -> AlongPath:
        """This run against its prediction every ``spacing_m`` metres (and at every waypoint)."""
        profile = self.prediction
        s = np.union1d(np.arange(0.0, profile.length, spacing_m), profile.waypoint_s)
        return along_path(profile, self.plan_poses, [self.trace], s)

    @property
    def final_estimation_error(self) -> float:
        """|true position − believed position| at the end (m): what the robot does not know."""
        return float(np.linalg.norm(self.truth[-1, :2] - self.belief[-1, :2]))

    @property
    def final_goal_error(self) -> float:
        """|true position − goal| at the end (m): where the robot really stopped."""
        return float(np.linalg.norm(self.truth[-1, :2] - self.plan_poses[-1, :2]))

    @property
    def predicted_goal_sigma(self) -> float:
        """sqrt(tr Σ_xy) of the predicted goal covariance (m)."""
        return float(np.sqrt(np.trace(self.plan_covariances[-1][:2, :2])))


def _ensure_local_discovery(say: Callable[[str], None]) -> None:
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        say("ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (DDS discovery stays on this machine)")
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(1 + (os.getpid() % 100))
        say(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} (private domain)")


def run_demo(goal: Sequence[float] = (37.0, 12.0), methods: Sequence[str] = ("brm", "shortest"),
             seed: int = 1, out_dir: str | Path = "out/demo", record_bag: bool = True,
             max_sim_time_s: float = 400.0, planner_overrides: Optional[dict] = None,
             say: Callable[[str], None] = print) -> list[RunResult]:
    """Run the closed loop once per method; returns one :class:`RunResult` each.

    Parameters
    ----------
    goal : (x, y)
        Goal position in the map frame (m).
    methods : sequence of str
        Planner ``search.method`` of each run, in order.
    seed : int
        Simulator seed (the same for every run).
    out_dir : path
        Where the bag(s) go.
    record_bag : bool
        Record the first run into ``out_dir/bag_<method>``.
    max_sim_time_s : float
        Simulated-time limit per run.
    planner_overrides : dict, optional
        Extra planner parameters (name → value).
    say : callable
        Progress output.
    """
    _ensure_local_discovery(say)
    import rclpy
    from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMessage
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import PointCloud2

    from msg_adapters import cloud_to_covariances, path_to_poses, pose_with_covariance_stamped_to_gaussian

    from ..nodes.executors import PromptMultiThreadedExecutor
    from ..nodes.localizer_node import LocalizerNode
    from brm_ros.nodes.planner.node import PlannerNode
    from ..nodes.sim_node import SimNode

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    context = Context()
    rclpy.init(context=context)
    results: list[RunResult] = []
    executor = PromptMultiThreadedExecutor(num_threads=4, context=context)
    try:
        overrides = [Parameter(k, value=v) for k, v in (planner_overrides or {}).items()]
        planner = PlannerNode(context=context, parameter_overrides=overrides)
        driver = rclpy.create_node("brm_demo_driver", context=context)
        executor.add_node(planner)
        executor.add_node(driver)
        goal_pub = driver.create_publisher(PoseStamped, "/goal_pose", 10)
        latest: dict = {}
        truth_log: list = []

        def keep(name):
            def store(msg):
                latest[name] = msg
            return store

        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        driver.create_subscription(PointCloud2, "/brm_planner/plan_covariance", keep("cloud"), latched)
        driver.create_subscription(PathMessage, "/brm_planner/plan", keep("path"), latched)
        driver.create_subscription(PoseWithCovarianceStamped, "/belief", keep("belief"), latched)
        driver.create_subscription(Odometry, "/ground_truth", lambda m: truth_log.append(m), 50)

        def spin_until(condition: Callable[[], bool], timeout_s: float) -> bool:
            deadline = time.monotonic() + timeout_s
            while not condition():
                if time.monotonic() > deadline:
                    return False
                executor.spin_once(timeout_sec=0.05)
            return True

        if not spin_until(lambda: goal_pub.get_subscription_count() > 0, 30.0):
            raise RuntimeError("the planner's /goal_pose subscription did not appear within 30 s")

        for run_index, method in enumerate(methods):
            wall = time.perf_counter()
            planner.set_parameters([Parameter("search.method", value=method)])
            # The localizer runs on the simulator's /clock, so that its initial
            # belief is not stamped in wall time, after every simulated message.
            localizer = LocalizerNode(context=context, parameter_overrides=[Parameter("use_sim_time", value=True)])
            executor.add_node(localizer)
            latest.pop("belief", None)
            spin_until(lambda: "belief" in latest, 15.0)
            start_mean, _ = pose_with_covariance_stamped_to_gaussian(latest["belief"])

            recorder = writer = None
            bag_path = None
            if record_bag and run_index == 0:
                from ..bag import BagWriter, record
                bag_path = out_dir / f"bag_{method}"
                if bag_path.exists():
                    import shutil
                    shutil.rmtree(bag_path)
                writer = BagWriter(bag_path)
                recorder = record(driver, RECORDED_TOPICS, writer)
                # Record from the goal on: wait until the recorder hears /goal_pose.
                spin_until(lambda: goal_pub.get_subscription_count() > 1, 10.0)

            # Send the goal (RViz "2D Goal Pose"): the planner plans from its current
            # belief. For the first goal the roadmap is still being built; the goal
            # stays active and is planned as soon as the roadmap is ready.
            goal_message = PoseStamped()
            goal_message.header.frame_id = "map"
            goal_message.pose.position.x, goal_message.pose.position.y = float(goal[0]), float(goal[1])
            goal_message.pose.orientation.w = 1.0
            path = None
            asked = time.perf_counter()
            for _ in range(5):
                latest.pop("path", None)
                latest.pop("cloud", None)
                goal_pub.publish(goal_message)
                spin_until(lambda: "path" in latest and len(latest["path"].poses) > 0, 120.0)
                candidate = latest.get("path")
                if candidate is not None and len(candidate.poses) and np.hypot(
                        candidate.poses[0].pose.position.x - start_mean[0],
                        candidate.poses[0].pose.position.y - start_mean[1]) < 0.5:
                    path = candidate
                    break
            planning_s = time.perf_counter() - asked
            if path is None:
                raise RuntimeError(f"{method}: the planner returned no plan from the current belief "
                                   "(see /diagnostics)")
            spin_until(lambda: "cloud" in latest and latest["cloud"].width == len(path.poses), 10.0)
            plan_poses = path_to_poses(path)
            _, plan_covariances, plan_uncertainty = cloud_to_covariances(latest["cloud"])
            profile = _planned_profile(planner, plan_poses, goal)
            if profile is None:
                say(f"[{method}] the planner's plan could not be matched to /brm_planner/plan: "
                    "σ(s) only at the waypoints")
            say(f"[{method}] plan of {len(plan_poses)} waypoints from "
                f"({start_mean[0]:.2f}, {start_mean[1]:.2f}); predicted goal σ = "
                f"{np.sqrt(np.trace(plan_covariances[-1][:2, :2])):.3f} m")

            sim = SimNode(context=context, parameter_overrides=[
                Parameter("step_mode", value=True), Parameter("seed", value=int(seed))])
            executor.add_node(sim)
            spin_until(lambda: sim.simulation.follower.has_path, 10.0)
            if recorder is not None:   # the first odometry and ranges go into the bag too
                spin_until(lambda: not recorder.missing_topics, 10.0)
            truth, belief, belief_cov, follower_index = [], [], [], []
            arrived = False
            steps = int(max_sim_time_s / sim.settings.control_period)
            counters = localizer.fusion.counters

            def localizer_caught_up() -> bool:
                taken = counters.ranges_applied + counters.ranges_rejected + counters.ranges_ignored \
                    + len(localizer.fusion._pending)
                return counters.odometry >= sim.odometry_published and taken >= sim.ranges_published

            for index in range(steps):
                result = sim.step()
                stamp = result.time
                # Deliver all of this period's odometry and ranges to the localizer
                # before the next period, so that none is applied late.
                spin_until(localizer_caught_up, 5.0)
                spin_until(lambda: "belief" in latest and _stamp_s(latest["belief"]) >= stamp - 1e-9, 2.0)
                mean, covariance = pose_with_covariance_stamped_to_gaussian(latest["belief"])
                truth.append(result.true_pose)
                belief.append(mean)
                belief_cov.append(covariance)
                follower_index.append(sim.simulation.follower.next_index)
                if index % 200 == 0:
                    say(f"[{method}] t = {stamp:6.1f} s, at ({result.true_pose[0]:5.1f}, "
                        f"{result.true_pose[1]:5.1f}), belief error "
                        f"{np.linalg.norm(result.true_pose[:2] - mean[:2]):.3f} m")
                if result.arrived:
                    arrived = True
                    break
            spin_until(lambda: False, 0.2)
            if recorder is not None:
                recorder.stop()
                writer.close()
            results.append(RunResult(method, plan_poses, plan_covariances, plan_uncertainty, np.array(truth),
                                     np.array(belief), np.array(belief_cov), arrived, float(result.time),
                                     time.perf_counter() - wall, planning_s,
                                     str(bag_path) if bag_path else None,
                                     targets_from_follower_indices(follower_index), profile))
            say(f"[{method}] {'arrived' if arrived else 'TIMEOUT'} after {result.time:.1f} s simulated; "
                f"true final error {results[-1].final_estimation_error:.3f} m; localizer {localizer.fusion.counters}")
            for node in (sim, localizer):
                executor.remove_node(node)
                node.destroy_node()
    finally:
        executor.shutdown()
        rclpy.shutdown(context=context)
    return results


def _planned_profile(planner, plan_poses: np.ndarray, goal) -> Optional[PredictedProfile]:
    """Every EKF step of the plan the planner node just published, or None if it is not that plan.

    The node keeps its last outcome (plan and start belief); attaching the same
    start and goal to the same roadmap gives the query the plan was searched on.
    """
    outcome = planner.last_outcome
    graph = planner.state.graph
    if outcome is None or outcome.plan is None or graph is None or outcome.generation != graph.generation:
        return None
    waypoints = outcome.plan.waypoints
    if waypoints.shape[0] != plan_poses.shape[0] or not np.allclose(waypoints[:, :2], plan_poses[:, :2],
                                                                     atol=1e-6):
        return None
    query = graph.planner.attach(outcome.start_pose, np.asarray(goal, float)[:2])
    return predicted_profile(query, outcome.plan)


def _stamp_s(message) -> float:
    return message.header.stamp.sec + 1e-9 * message.header.stamp.nanosec


def plot_demo(path: str | Path, results: Sequence[RunResult], map_yaml: str | Path,
              beacons_yaml: str | Path, spacing_m: float = 4.0) -> None:
    """Write :func:`demo_figure` to ``path`` (PNG)."""
    import matplotlib.pyplot as plt

    figure = demo_figure(results, map_yaml, beacons_yaml, spacing_m)
    figure.savefig(path, dpi=DEMO_DPI)
    plt.close(figure)


#: Resolution of the demo's PNG.
DEMO_DPI = 110


def demo_figure(results: Sequence[RunResult], map_yaml: str | Path, beacons_yaml: str | Path,
                spacing_m: float = 4.0):
    """The demo's figure: per method (one column each) its map panel and its σ(s) panel.

    Map panel: the plan (dashed) with predicted 1σ ellipses every
    ``spacing_m`` metres along it, the goal, the true and believed paths and
    the final error (true → believed position). σ(s) panel: predicted σ at
    every EKF step against the distance travelled along the plan, the
    localizer's σ and |true − believed| of the run, on a y-axis shared by the
    methods.
    """
    import matplotlib.pyplot as plt

    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml
    from brm_ros.planning.plotting import METHOD_COLOURS
    from brm_ros.planning.world.planning_world import PlanningWorld
    from .figures import draw_method_map, draw_sigma_profile

    occupancy_map = load_map_yaml(map_yaml)
    world = PlanningWorld(occupancy_map, load_beacons_yaml(beacons_yaml)[1])
    width, height = occupancy_map.size_m
    columns = max(len(results), 1)
    panel_width = 8.0
    figure, axes = plt.subplots(2, columns, squeeze=False, layout="constrained",
                                figsize=(panel_width * columns, panel_width * height / width + 1.6 + 3.8),
                                gridspec_kw={"height_ratios": [panel_width * height / width + 1.6, 3.8]})
    for column, result in enumerate(results):
        colour = METHOD_COLOURS.get(result.method, "k")
        draw_method_map(axes[0, column], world, result.method, result.prediction, result.plan_poses, colour,
                        truth=result.truth, belief=result.belief, spacing_m=spacing_m,
                        title=f"{result.method}: {result.length_m:.1f} m, predicted goal σ "
                              f"{result.predicted_goal_sigma:.2f} m, final |true − believed| "
                              f"{result.final_estimation_error:.2f} m ({'arrived' if result.arrived else 'TIMEOUT'})")
        draw_sigma_profile(axes[1, column], result.method, result.prediction, result.along_path(), colour)
        if column:
            axes[1, column].sharey(axes[1, 0])
    for ax in axes[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=4, fontsize=8, frameon=False)
    figure.get_layout_engine().set(h_pad=0.2)
    figure.suptitle("Closed loop (one run per method, same seed): prediction vs execution", fontsize=12)
    return figure


def summary_table(results: Sequence[RunResult]) -> str:
    """The demo's table as text: the prediction and the executed run side by side."""
    lines = [f"{'method':<9} {'plan [m]':>9} {'pred. σ goal [m]':>17} {'localizer σ [m]':>16} "
             f"{'|true − believed| [m]':>22} {'|true − goal| [m]':>18} {'sim time [s]':>12} {'arrived':>8}"]
    for r in results:
        lines.append(f"{r.method:<9} {r.length_m:>9.1f} {r.predicted_goal_sigma:>17.3f} "
                     f"{r.final_localizer_sigma:>16.3f} {r.final_estimation_error:>22.3f} "
                     f"{r.final_goal_error:>18.3f} {r.sim_time_s:>12.1f} {str(r.arrived):>8}")
    lines.append("σ = sqrt(tr Σxy) at the goal; one run is one sample of |true − believed| "
                 "(the Monte Carlo gives the rms)")
    return "\n".join(lines)
