"""``speed`` (paper Fig. 6a/b): search time with one-step transfers (``brm``) vs sequential EKF (``brm-ekf``).

Design
------
* **Maps**: obstacle-free squares of ``sizes`` m a side (30-100 m full size),
  0.5 m cells; ``layouts`` maps per size.
* **Beacons**: a fixed count (``beacons``) uniform over the map, whatever its size
  (the paper: "the number of sensors was held constant").
* **Roadmap**: uniform nodes in proportion to the area (``node_density`` per m²,
  "to maintain consistent trajectory lengths"), k nearest neighbours, 0.2 m
  EKF steps; the build time of the transfers is recorded.
* **Queries**: ``queries`` random start/goal pairs per map, at least
  ``min_separation × size`` apart. Each query is searched with ``brm``
  (Alg. 2 applying one stored transfer per edge) and ``brm-ekf`` (the same
  search, each edge propagated by its sequential EKF steps); the time is the
  best of ``repeats`` runs. Both must return the same path (checked, and
  reported in the ``same_path`` column).
* **Depth**: the number of edges on the returned path (the search tree's
  depth at the goal) and the BFS hop distance from start to goal.

Times are wall-clock and so depend on the machine and its load (the two
searches of a query are timed back to back, so their ratio is the robust
number); everything else is reproducible.
"""
from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from ..core.motion_model import ControlNoise
from ..core.range_model import RangeModel
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from .execute import seed_int, trial_seed
from .quality import START_COVARIANCE, _free_map
from .runner import finish, format_table, run_trials, write_csv

NAME = "speed"
TITLE = "Search time: one-step transfers vs standard EKF updates (paper Fig. 6)"
HAS_LAYOUTS = True


@dataclass(frozen=True)
class SpeedConfig:
    sizes: tuple = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
    layouts: int = 2
    queries: int = 3
    repeats: int = 2
    seed: int = 2009
    beacons: int = 30
    node_density: float = 0.04        # nodes per m² (400 nodes on 100 m × 100 m)
    k: int = 10
    step_length: float = 0.2
    resolution: float = 0.5
    min_separation: float = 0.3       # start-goal distance, fraction of the side
    max_range: float = 10.0
    std_offset: float = 0.3
    name: str = NAME

    @property
    def runs(self) -> int:            # the CLI's --runs: repeats of each timing
        return self.repeats


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> SpeedConfig:
    base = SpeedConfig(sizes=(30.0, 50.0), layouts=1, queries=2, repeats=1, step_length=0.5, seed=seed) if quick \
        else SpeedConfig(seed=seed)
    changes = {"layouts": layouts, "repeats": runs}
    return dataclasses.replace(base, **{k: v for k, v in changes.items() if v is not None})


def _best_time(function, repeats: int):
    best, result = np.inf, None
    for _ in range(max(1, repeats)):
        result = function()
        best = min(best, result.search_s)
    return best, result


def hop_distance(query, source: int, target: int) -> int:
    """BFS depth: fewest edges from ``source`` to ``target`` on the query graph."""
    roadmap = query.roadmap
    rows = np.concatenate([roadmap.edge_source, query.extra_source])
    cols = np.concatenate([roadmap.edge_target, query.extra_target])
    graph = csr_matrix((np.ones(rows.size), (rows, cols)), shape=(query.node_count,) * 2)
    hops = shortest_path(graph, directed=True, unweighted=True, indices=source)
    return int(hops[target]) if np.isfinite(hops[target]) else -1


def speed_trial(task: tuple) -> list[dict]:
    """One map (size index, layout): build the roadmap, time ``queries`` searches with both methods."""
    cfg, size_index, layout = task
    size = float(cfg.sizes[size_index])
    sequence = trial_seed(cfg.seed, size_index, layout)
    beacon_seq, roadmap_seq, query_seq = sequence.spawn(3)
    margin = 0.05 * size
    beacons = np.random.default_rng(beacon_seq).uniform(margin, size - margin, (cfg.beacons, 2))
    model = RangeModel(std_slope=0.0, std_offset=cfg.std_offset, max_range=cfg.max_range, line_of_sight=False)
    world = PlanningWorld(_free_map(size, cfg.resolution), beacons, ControlNoise(), model, robot_radius=0.2)
    samples = max(10, int(round(cfg.node_density * size * size)))
    clock = time.perf_counter()
    roadmap = build_roadmap(world, RoadmapParams(samples=samples, sampler="uniform", k=cfg.k,
                                                 seed=seed_int(roadmap_seq), step_length=cfg.step_length))
    build_s = time.perf_counter() - clock
    rng = np.random.default_rng(query_seq)
    rows = []
    for query_index in range(cfg.queries):
        while True:
            start, goal = rng.uniform(margin, size - margin, (2, 2))
            if np.hypot(*(goal - start)) >= cfg.min_separation * size:
                break
        heading = float(np.arctan2(*(goal - start)[::-1]))
        try:
            query = attach_query(roadmap, [*start, heading], goal)
            # The paper's comparison: the same (reference) search loop, transfers vs sequential EKF steps.
            brm_s, brm = _best_time(lambda: plan_query(query, START_COVARIANCE, "brm", compiled=False),
                                    cfg.repeats)
            ekf_s, ekf = _best_time(lambda: plan_query(query, START_COVARIANCE, "brm-ekf"), cfg.repeats)
            fast_s, fast = _best_time(lambda: plan_query(query, START_COVARIANCE, "brm"), cfg.repeats)
        except PlanningError as error:
            rows.append({"size_m": size, "layout": layout, "query": query_index, "error": str(error)})
            continue
        rows.append({
            "size_m": size, "layout": layout, "query": query_index,
            "nodes": roadmap.node_count, "edges": roadmap.edge_count,
            "steps_per_edge": roadmap.mean_steps_per_edge(),
            "build_s": build_s, "transfers_build_s": float(roadmap.timing["transfers"]),
            "brm_search_s": brm_s, "brm_ekf_search_s": ekf_s, "ratio": ekf_s / brm_s,
            "brm_compiled_search_s": fast_s, "compiled_ratio": ekf_s / fast_s,
            "compiled_same_path": fast.nodes == brm.nodes,
            "brm_expansions": brm.expansions, "brm_ekf_expansions": ekf.expansions,
            "path_edges": len(brm.edges), "bfs_depth": hop_distance(query, query.start, query.goal),
            "path_length_m": brm.length_m, "straight_m": float(np.hypot(*(goal - start))),
            "same_path": brm.nodes == ekf.nodes,
            "max_covariance_difference": float(np.abs(brm.covariances - ekf.covariances).max()),
            "error": "",
        })
    return rows


def tasks(cfg: SpeedConfig) -> list[tuple]:
    return [(cfg, s, layout) for s in range(len(cfg.sizes)) for layout in range(cfg.layouts)]


def summarise(cfg: SpeedConfig, rows: list[dict]) -> list[dict]:
    """Per map size: nodes, mean times, ratio (median and range), build time of the transfers."""
    out = []
    for size in cfg.sizes:
        subset = [r for r in rows if r["size_m"] == float(size)]
        if not subset:
            continue
        ratio = np.array([r["ratio"] for r in subset])
        out.append({
            "size_m": float(size), "queries": len(subset),
            "nodes": float(np.mean([r["nodes"] for r in subset])),
            "steps_per_edge": float(np.mean([r["steps_per_edge"] for r in subset])),
            "path_edges": float(np.mean([r["path_edges"] for r in subset])),
            "path_length_m": float(np.mean([r["path_length_m"] for r in subset])),
            "brm_search_s": float(np.mean([r["brm_search_s"] for r in subset])),
            "brm_ekf_search_s": float(np.mean([r["brm_ekf_search_s"] for r in subset])),
            "brm_compiled_search_s": float(np.mean([r["brm_compiled_search_s"] for r in subset])),
            "compiled_ratio_median": float(np.median([r["compiled_ratio"] for r in subset])),
            "ratio_median": float(np.median(ratio)), "ratio_min": float(ratio.min()),
            "ratio_max": float(ratio.max()),
            "transfers_build_s": float(np.mean([r["transfers_build_s"] for r in subset])),
            "build_over_ekf_search": float(np.mean([r["transfers_build_s"] / r["brm_ekf_search_s"]
                                                    for r in subset])),
            "same_path": all(bool(r["same_path"]) and bool(r["compiled_same_path"]) for r in subset),
        })
    return out


def plot(rows: list[dict], path: str) -> None:
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for ax, key, label in ((axes[0], "path_edges", "search depth: edges on the path"),
                           (axes[1], "path_length_m", "path length [m]")):
        x = np.array([r[key] for r in rows], float)
        ax.semilogy(x, [r["brm_ekf_search_s"] for r in rows], "x", color="tab:red",
                    label="search with standard EKF updates (brm-ekf)")
        ax.semilogy(x, [r["brm_search_s"] for r in rows], "o", mfc="none", color="tab:blue",
                    label="search with one-step transfers (brm)")
        ax.set_xlabel(label)
        ax.set_ylabel("search time [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_title("(a) time vs search depth")
    axes[1].set_title("(b) time vs path length")
    x = np.array([r["path_length_m"] for r in rows])
    sizes = np.array([r["size_m"] for r in rows])
    scatter = axes[2].scatter(x, [r["ratio"] for r in rows], c=sizes, cmap="viridis", s=18)
    figure.colorbar(scatter, ax=axes[2], label="map side [m]")
    axes[2].axhline(100, color="k", linestyle=":", linewidth=1, label="paper: > 100×")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("path length [m]")
    axes[2].set_ylabel("brm-ekf time / brm time")
    axes[2].set_title("(c) speed-up per query")
    axes[2].grid(alpha=0.3, which="both")
    axes[2].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


COLUMNS = [
    ("size_m", "map side [m]", "g"), ("queries", "queries", "d"), ("nodes", "nodes", ".0f"),
    ("steps_per_edge", "steps/edge", ".1f"), ("path_edges", "depth", ".1f"), ("path_length_m", "path [m]", ".1f"),
    ("brm_search_s", "brm [s]", ".4f"), ("brm_ekf_search_s", "brm-ekf [s]", ".4f"),
    ("ratio_median", "ratio (median)", ".1f"), ("ratio_min", "min", ".1f"), ("ratio_max", "max", ".1f"),
    ("brm_compiled_search_s", "brm compiled [s]", ".4f"), ("compiled_ratio_median", "brm-ekf / compiled", ".0f"),
    ("transfers_build_s", "transfer build [s]", ".3f"), ("build_over_ekf_search", "build / brm-ekf search", ".2f"),
    ("same_path", "same path", ""),
]


def run(cfg: SpeedConfig, executor, out_dir: str):
    started = time.perf_counter()
    os.makedirs(out_dir, exist_ok=True)
    rows = [row for trial in run_trials(executor, speed_trial, tasks(cfg), label=NAME) for row in trial]
    good = [row for row in rows if not row.get("error")]
    trials_csv = os.path.join(out_dir, "trials.csv")
    write_csv(trials_csv, rows, list(good[0].keys()) if good else None)
    summary = summarise(cfg, good)
    summary_csv = os.path.join(out_dir, "summary.csv")
    write_csv(summary_csv, summary)
    figure = os.path.join(out_dir, "speed.png")
    plot(good, figure)
    table = format_table(summary, COLUMNS)
    ratio = np.array([r["ratio"] for r in good])
    notes = (f"{len(good)} queries over {len(cfg.sizes)} map sizes × {cfg.layouts} maps, {cfg.beacons} beacons, "
             f"{cfg.node_density:g} nodes/m², best of {cfg.repeats} timings. Speed-up brm-ekf/brm: median "
             f"{np.median(ratio):.1f}×, range {ratio.min():.1f}-{ratio.max():.1f}× (the same Python search loop); "
             f"brm-ekf / compiled brm: median {np.median([r['compiled_ratio'] for r in good]):.0f}×."
             + (f" {len(rows) - len(good)} queries failed to plan." if len(rows) > len(good) else ""))
    return finish(NAME, out_dir, [trials_csv, summary_csv, figure], table, summary, started, notes)
