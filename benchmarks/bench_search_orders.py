"""Benchmark: issue 22's candidates for a search that scales, each measured against the shipped FIFO order.

Issue 22 item 4 asks for ``brm`` <= 10x compiled Dijkstra at every roadmap size
up to 20,000 nodes, and names its candidates: a best-first (or bucket) order by
the measure instead of FIFO, fewer re-expansions, pruning by bounds. This
script measures each of them on the same roadmaps and queries as
``bench_search.py`` (its worlds, pairs and parameters):

* ``fifo``: the shipped compiled loop (paper Alg. 2; a node improved while it
  waits keeps its place in the queue and is expanded with its newest label);
* ``best_first``: the same loop popping the node of least measure (a binary
  heap, lazy deletion, ties by push order): Dijkstra's order for the belief;
* ``bucket_order``: best-first by the measure's octave (floor(log2 measure)),
  first in, first out among nodes of one octave;
* ``move_to_back``: the other reading of the paper's "a node n' replaces any
  current queue member n' when pushed onto the queue": the improved node goes
  to the back (lazy deletion);
* ``slf``: FIFO with Bertsekas' "small label first" (the label-correcting
  literature's rule for fewer re-expansions): a node entering the queue goes
  to the front when its measure is below the front node's, else to the back;
* ``pape`` (only with ``--orders``: one office query at 20,000 nodes did not
  finish in 15 minutes): the
  D'Esopo-Pape rule, the other classic one: a node queued before goes to the
  front, a new one to the back (exponential in the worst case);
* ``bound``: in the FIFO run, how many candidates a lower bound would reject
  before their drive. With Z = Wᵀ and Y = -J (J ⪰ 0) the drive is
  Σ' = X + W (Σ0⁻¹ + J)⁻¹ Wᵀ, so tr Σ' >= tr X + λmin(WᵀW) t / (1 + t λmax(J)) for
  t = tr Σ0 (tr(N G) >= λmin(G) tr N; N ⪰ (Σ0⁻¹ + λmax(J) I)⁻¹, whose trace
  Σ σᵢ/(1 + σᵢ λ) >= t/(1 + t λ) since σ/(1 + σλ) is concave and 0 at 0). The
  count checks that the bound never rejects a winner. Edges where Z = Wᵀ or
  J ⪰ 0 fail beyond rounding get tr X alone;
* where FIFO's time goes: the cycle counter read around each phase of an
  expansion (pop, gather, sort and turn, drive, compare and label).

The variants are the shipped kernel's source with its queue rule rewritten
(asserted substitutions: a change of the kernel fails here loudly), compiled
in a temporary folder; each runs through ``plan_query(..., compiled=True)``
with :func:`brm_ros.planning.search.compiled_search._kernels` pointed at it,
so its time is measured as the product's. Per map and size it prints the
expansions per node, the search time and its ratio to Dijkstra's (median over
the pairs), and each order's goal trace against FIFO's (geometric mean of the
ratio; below 1 is a less uncertain goal).

    python benchmarks/bench_search_orders.py [--sizes 2000 8000 20000]
                                             [--maps office synthetic warehouse] [--pairs 3] [--repeats 3]
                                             [--orders fifo best_first bucket_order move_to_back slf]
"""
from __future__ import annotations

import argparse
import importlib.util
import inspect
import os
import sys
import tempfile
import types
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from bench_search import (COVARIANCE, MAP_NAMES, SCALE_RATIO, best_of, free_pairs, load, make_world,
                          roadmap_parameters)
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.belief_roadmap import build_roadmap
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.search import compiled_search
from brm_ros.planning.search._kernels import label_loop
from brm_ros.planning.search.dispatch import plan_query

ORDERS = ("fifo", "best_first", "bucket_order", "move_to_back", "slf")
#: Measured on request only (``--orders``): D'Esopo-Pape expands each node 4-31 times at 2,000 nodes (medians
#: over the queries; 179 on one office query).
SLOW_ORDERS = ("pape",)

#: The heap of ``best_first`` (keys, push numbers, nodes, records; n entries), ordered by (key, push number).
HEAP = '''

@jit.njit
def heap_push(keys, seqs, nodes, recs, n, key, seq, node, rec):
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] < key or (keys[p] == key and seqs[p] < seq):
            break
        keys[i], seqs[i], nodes[i], recs[i] = keys[p], seqs[p], nodes[p], recs[p]
        i = p
    keys[i], seqs[i], nodes[i], recs[i] = key, seq, node, rec
    return n + 1


@jit.njit
def heap_pop(keys, seqs, nodes, recs, n):
    node, rec = nodes[0], recs[0]
    n -= 1
    key, seq, last_node, last_rec = keys[n], seqs[n], nodes[n], recs[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and (keys[c + 1] < keys[c] or (keys[c + 1] == keys[c] and seqs[c + 1] < seqs[c])):
            c += 1
        if key < keys[c] or (key == keys[c] and seq < seqs[c]):
            break
        keys[i], seqs[i], nodes[i], recs[i] = keys[c], seqs[c], nodes[c], recs[c]
        i = c
    if n > 0:
        keys[i], seqs[i], nodes[i], recs[i] = key, seq, last_node, last_rec
    return node, rec, n


@jit.njit
def grow(keys, seqs, nodes, recs, n):
    keys2, seqs2 = np.empty(2 * keys.shape[0]), np.empty(2 * keys.shape[0], np.int64)
    nodes2, recs2 = np.empty(2 * keys.shape[0], np.int64), np.empty(2 * keys.shape[0], np.int64)
    for i in range(n):
        keys2[i], seqs2[i], nodes2[i], recs2[i] = keys[i], seqs[i], nodes[i], recs[i]
    return keys2, seqs2, nodes2, recs2

'''

POP = """    while size_q > 0:
        node = queue[head]
        head = (head + 1) % count
        size_q -= 1
        queued[node] = False
"""
PUSH = """            if target != goal and not queued[target]:
                queue[(head + size_q) % count] = target
                queued[target] = True
                size_q += 1
"""
SETUP = """    size_q = 1
    expansions = 0
"""
PREFETCH = "        if size_q > 1:"
DRIVE = """            o00, o01, o02, o11, o12, o22 = drive(S, c00[p], c01[p], c02[p], c11[p], c12[p], c22[p], size == 3)
            value_s[e] = measure6(o00, o01, o02, o11, o12, o22, kind, size)
"""
SIGNATURE = "size: int, minmax: bool):"
RETURN = "    return path, path_edges, expansions, cov, arrival, record, record_node, record_parent\n"


def front_push(condition: str, also_at_back: str = "") -> str:
    """FIFO's push with a node entering the queue at its front when ``condition`` holds (the ring buffer's
    head steps back), else at its back, as FIFO (then ``also_at_back`` runs: lines indented for that branch)."""
    return f"""            if target != goal and not queued[target]:
                if {condition}:
                    head = (head - 1) % count
                    queue[head] = target
                else:
                    queue[(head + size_q) % count] = target
{also_at_back}                queued[target] = True
                size_q += 1
"""


#: Per variant: (old, new) substitutions of the shipped source.
VARIANTS = {
    "best_first": [
        ("@jit.njit\ndef label_search(", HEAP + "\n@jit.njit\ndef label_search("),
        (SETUP, SETUP + """    keys, seqs = np.empty(4 * count + 16), np.empty(4 * count + 16, np.int64)
    nodes_h, recs_h = np.empty(4 * count + 16, np.int64), np.empty(4 * count + 16, np.int64)
    pushes = 1
    heap_size = heap_push(keys, seqs, nodes_h, recs_h, 0, value[start], 0, start, 0)
"""),
        (POP, """    while heap_size > 0:
        node, popped, heap_size = heap_pop(keys, seqs, nodes_h, recs_h, heap_size)
        if popped != record[node]:
            continue
"""),
        (PREFETCH, "        if False:"),
        (PUSH, """            if target != goal:
                if heap_size == keys.shape[0]:
                    keys, seqs, nodes_h, recs_h = grow(keys, seqs, nodes_h, recs_h, heap_size)
                heap_size = heap_push(keys, seqs, nodes_h, recs_h, heap_size, new_value, pushes, target, records - 1)
                pushes += 1
"""),
    ],
    "move_to_back": [
        (SETUP, SETUP + """    line_nodes, line_recs = np.empty(4 * count + 16, np.int64), np.empty(4 * count + 16, np.int64)
    line_nodes[0], line_recs[0] = start, 0
    line_head, line_end = 0, 1
"""),
        (POP, """    while line_head < line_end:
        node, popped = line_nodes[line_head], line_recs[line_head]
        line_head += 1
        if popped != record[node]:
            continue
"""),
        (PREFETCH, "        if False:"),
        (PUSH, """            if target != goal:
                if line_end == line_nodes.shape[0]:
                    grown_nodes, grown_recs = np.empty(2 * line_end, np.int64), np.empty(2 * line_end, np.int64)
                    for i in range(line_end):
                        grown_nodes[i], grown_recs[i] = line_nodes[i], line_recs[i]
                    line_nodes, line_recs = grown_nodes, grown_recs
                line_nodes[line_end], line_recs[line_end] = target, records - 1
                line_end += 1
"""),
    ],
    "fifo_bound_count": [
        (SIGNATURE, "size: int, minmax: bool, bound_x, bound_w, bound_j, counts):"),
        (DRIVE, """            bound = -np.inf
            if S_edge[e] >= 0:
                t = c00[p] + c11[p] + c22[p]
                bound = bound_x[S_edge[e]] + bound_w[S_edge[e]] * t / (1.0 + t * bound_j[S_edge[e]])
            counts[0] += 1
            if bound > value[c_target[e]]:
                counts[1] += 1
""" + DRIVE + """            if bound > value[c_target[e]] and value_s[e] <= value[c_target[e]]:
                counts[2] += 1                    # a winner the bound would reject: must stay 0
"""),
    ],
    "slf": [(PUSH, front_push("size_q > 0 and new_value < value[queue[head]]"))],    # brm's measure
    "pape": [
        (SETUP, SETUP + """    queued_before = np.zeros(count, np.bool_)
    queued_before[start] = True
"""),
        (PUSH, front_push("queued_before[target]", also_at_back="                    queued_before[target] = True\n")),
    ],
}


#: Cycle counter (llvm.readcyclecounter) for ``fifo_phases``.
CYCLES = '''

@intrinsic
def cycle_counter(typingctx):
    def codegen(context, builder, signature, args):
        function = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                                  "llvm.readcyclecounter")
        return builder.call(function, [])
    return types.int64(), codegen

'''
PHASES = ("pop and prefetch", "gather the candidates", "sort and turn", "drive", "compare and label")


def _phase(index: int, comment: str, indent: str = "        ") -> tuple[str, str]:
    """Close phase ``index`` just before the line with ``comment``."""
    return (f"{indent}{comment}", f"{indent}_now = cycle_counter(); cycles[{index}] += _now - _then; _then = _now\n"
            f"{indent}{comment}")


VARIANTS["fifo_phases"] = [
    ("@jit.njit\ndef wrap_turn(", CYCLES + "\n@jit.njit\ndef wrap_turn("),
    (SIGNATURE, "size: int, minmax: bool, cycles):"),
    (POP, POP.replace("        node = queue[head]\n", "        _then = cycle_counter()\n        node = queue[head]\n")),
    _phase(0, "# 1. Candidates in out-edge order, with their turns."),
    _phase(1, "# 2. Sort by (steps, reads), decreasing (counting sort, stable), and turn."),
    _phase(2, "# 3. Drive far enough for the measure (the measure's block; most candidates lose)."),
    _phase(3, "# 4. Compare in out-edge order; winners get their full Σ and a label."),
    ("    path = np.empty(0, np.int64)\n", "        cycles[4] += cycle_counter() - _then\n    path = np.empty(0, np.int64)\n"),
]

#: best-first by the measure's octave, first in, first out within one: floor(log2 measure) as the heap key
VARIANTS["bucket_order"] = [(old, new.replace("value[start], 0, start", "np.floor(np.log2(value[start])), 0, start")
                                     .replace("new_value, pushes", "np.floor(np.log2(new_value)), pushes"))
                            for old, new in VARIANTS["best_first"]]


def rewritten_source(name: str) -> str:
    """The shipped kernel module's source with ``name``'s substitutions (each must match exactly once)."""
    source = inspect.getsource(label_loop)
    for old, new in VARIANTS[name]:
        if source.count(old) != 1:
            raise RuntimeError(f"{name}: the shipped kernel changed, cannot rewrite {old.strip()[:60]!r}")
        source = source.replace(old, new)
    return source


def variant_module(name: str, folder: Path) -> types.ModuleType:
    """:func:`rewritten_source` as a module in ``folder`` (numba compiles its kernels on their first call)."""
    path = folder / f"label_loop_{name}.py"
    path.write_text(rewritten_source(name))
    spec = importlib.util.spec_from_file_location(f"label_loop_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Instrumented:
    """A kernel module whose ``label_search`` runs an instrumented variant with ``extras(args)`` appended."""

    def __init__(self, module: types.ModuleType, extras):
        self.module, self.extras = module, extras

    def label_search(self, *args):
        return self.module.label_search(*args, *self.extras(args))

    def __getattr__(self, name):
        return getattr(self.module, name)


def bound_constants(transfers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tr X, λmin(WᵀW), λmax(J)) per edge of (E, 6, 6) transfers, for ``fifo_bound_count``'s bound.

    λmin is 0 (the bound is tr X alone) where Z is not Wᵀ or J not PSD, to
    1e-12 and 1e-9 relative (the transfers' rounding); the bound's terms are
    shrunk by 1e-9, far above the kernels' rounding, so that a rejection is certain.
    """
    W, X, Y, Z = transfers[:, :3, :3], transfers[:, :3, 3:], transfers[:, 3:, :3], transfers[:, 3:, 3:]
    eigen_j = np.linalg.eigvalsh(-0.5 * (Y + np.swapaxes(Y, 1, 2)))
    transposed = np.swapaxes(W, 1, 2)
    valid = (np.all(np.abs(Z - transposed) <= 1e-12 * np.abs(W).max(axis=(1, 2), keepdims=True), axis=(1, 2))
             & (eigen_j[:, 0] >= -1e-9 * np.maximum(eigen_j[:, 2], 1.0)))
    gram = np.linalg.eigvalsh(transposed @ W)[:, 0]
    return (np.trace(X, axis1=1, axis2=2) * (1.0 - 1e-9), np.where(valid, np.maximum(gram, 0.0) * (1.0 - 1e-9), 0.0),
            np.maximum(eigen_j[:, 2], 0.0))


@contextmanager
def kernels(module):
    """compiled_search runs ``module``'s kernels inside the block."""
    shipped = compiled_search._kernels
    compiled_search._kernels = lambda: module
    try:
        yield
    finally:
        compiled_search._kernels = shipped


def orders_figure(measured: list, path: str, orders=ORDERS) -> None:
    """Left: brm / Dijkstra search time against roadmap nodes, per order (the largest over the maps, and each
    map faint). Right: every query's goal trace over FIFO's, per order (below 1: a less uncertain goal)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, (ratios, goals) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    maps = list(dict.fromkeys(row[0] for row in measured))
    sizes = sorted({samples for _, samples, *_ in measured})
    for index, order in enumerate(orders):
        colour = f"C{index}"
        for map_name in maps:
            rows = sorted((nodes, ratio) for m, nodes, o, ratio, _ in measured if m == map_name and o == order)
            ratios.loglog(*zip(*rows), "-", color=colour, alpha=0.3, lw=1)
        largest = [max(ratio for _, nodes, o, ratio, _ in measured if o == order and nodes == size)
                   for size in sizes]
        ratios.loglog(sizes, largest, "o-", color=colour, lw=2, label=f"{order} (largest over the maps)")
        relative = np.concatenate([rel for _, _, o, _, rel in measured if o == order])
        jitter = np.random.default_rng(index).uniform(-0.2, 0.2, relative.size)
        goals.scatter(index + jitter, relative, s=12, color=colour, alpha=0.7)
    ratios.axhline(SCALE_RATIO, color="k", lw=0.8, ls=":", label=f"issue 22's goal ({SCALE_RATIO:g}x)")
    ratios.set(xlabel="roadmap nodes (samples)", ylabel="brm / Dijkstra search time", title="search time, same roadmap "
               f"({', '.join(MAP_NAMES.get(m, m) for m in maps)})")
    ratios.minorticks_off()
    ratios.set_xticks(sizes, [f"{n:,}" for n in sizes])
    low, high = ratios.get_ylim()
    ticks = [t for t in (1, 2, 5, 10, 20, 50, 100, 200, 500) if low <= t <= high]
    ratios.set_yticks(ticks, [f"{t:g}x" for t in ticks])
    ratios.legend(fontsize=8)
    goals.axhline(1.0, color="k", lw=0.8)
    goals.set_xticks(range(len(orders)), orders)
    goals.set(ylabel="goal trace / FIFO's (each query)", title="plan quality: below 1 is a less uncertain goal")
    figure.savefig(path, dpi=110)
    print(f"figure: {path}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000, 8000, 20000], help="roadmap samples")
    parser.add_argument("--maps", nargs="+", default=["office", "synthetic", "warehouse"],
                        choices=["office", "synthetic", "warehouse"])
    parser.add_argument("--pairs", type=int, default=3, help="start/goal pairs per roadmap")
    parser.add_argument("--repeats", type=int, default=3, help="runs per pair and order (best kept)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--orders", nargs="+", default=list(ORDERS), choices=ORDERS + SLOW_ORDERS,
                        help="the orders to measure (FIFO always, the others against it)")
    parser.add_argument("--figure", default=None, help="save the ratios and goal traces per order (PNG)")
    args = parser.parse_args(argv)
    if not compiled_search.available():
        print("numba is not importable (or BRM_ROS_DISABLE_JIT is set): nothing to compare", file=sys.stderr)
        return 1
    print(f"load average {load()} (1, 5, 15 min) on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="brm_orders_") as folder:   # the variants and their numba cache
        return measure_orders(args, Path(folder))


def measure_orders(args, folder: Path) -> int:
    """The tables (and ``args.figure``) for ``args``' maps and sizes, the variants compiled in ``folder``."""
    orders = ("fifo", *[name for name in args.orders if name != "fifo"])   # the others are measured against it
    modules = {"fifo": label_loop, **{name: variant_module(name, folder) for name in orders[1:]}}
    counts, cycles = np.zeros(3, np.int64), np.zeros(len(PHASES), np.int64)
    roadmap_constants: list = []                    # bound_constants of the roadmap being measured
    counter = Instrumented(variant_module("fifo_bound_count", folder), lambda args: (*roadmap_constants, counts))
    clock = Instrumented(variant_module("fifo_phases", folder), lambda args: (cycles,))
    world, params = make_world({"map": "office", "seed": 0})    # compile every variant outside the clock
    start, goal = free_pairs(world, 1, 1)[0]
    roadmap = build_roadmap(world, roadmap_parameters(params, 400))
    query = attach_query(roadmap, start, goal)
    for module in modules.values():
        with kernels(module):
            plan_query(query, COVARIANCE, "brm", compiled=True)
    roadmap_constants[:] = bound_constants(roadmap.transfers)
    for shim in (counter, clock):                   # the search alone (a plan's follow-up runs the kernel too)
        with kernels(shim):
            compiled_search.label_search(query, COVARIANCE, "trace", "full", False)
    print("ms = search time (best of %d per pair, median over pairs); x = / Dijkstra's; exp = expansions per node; "
          "goal = goal trace / FIFO's (geometric mean), wins-losses against FIFO" % args.repeats)
    print(f"{'map':<10}{'nodes':>6}{'dijk':>7} | " + " | ".join(f"{name:^31}" for name in orders) + " | bound rejects")
    worst = {name: (0.0, "") for name in orders}
    measured = []                                   # (map, samples, order, ratio, goal traces / FIFO's)
    for map_name in args.maps:
        world, params = make_world({"map": map_name, "seed": args.seed})
        pairs = free_pairs(world, args.pairs, args.seed)
        for samples in args.sizes:
            roadmap = build_roadmap(world, roadmap_parameters(params, samples))
            rows = {name: [] for name in orders}
            dijkstra = []
            counts[:] = 0
            cycles[:] = 0
            roadmap_constants[:] = bound_constants(roadmap.transfers)
            for start, goal in pairs:
                try:
                    query = attach_query(roadmap, start, goal)
                    dijkstra.append(best_of(query, "shortest", args.repeats)[0])
                except PlanningError:               # a roadmap in pieces
                    continue
                for name in orders:
                    with kernels(modules[name]):
                        seconds, _, plan = best_of(query, "brm", args.repeats, compiled=True)
                    rows[name].append((seconds, plan.expansions / query.node_count, np.trace(plan.covariances[-1])))
                for shim in (counter, clock):             # the search alone (a plan's follow-up runs the kernel too)
                    with kernels(shim):
                        compiled_search.label_search(query, COVARIANCE, "trace", "full", False)
            if not dijkstra:
                print(f"{map_name:<10}{roadmap.node_count:>6} | no pair is connected")
                continue
            fifo_goal = np.array([row[2] for row in rows["fifo"]])
            cells = []
            for name in orders:
                seconds, per_node, goal_trace = (np.array(column) for column in zip(*rows[name]))
                ratio = float(np.median(seconds / np.array(dijkstra)))
                if ratio > worst[name][0]:
                    worst[name] = (ratio, f"{map_name} at {roadmap.node_count} nodes")
                relative = goal_trace / fifo_goal
                measured.append((map_name, samples, name, ratio, relative))
                cells.append(f"{np.median(seconds) * 1e3:>6.1f} ms {ratio:>5.1f}x {np.median(per_node):>4.1f} "
                             f"{np.exp(np.mean(np.log(relative))):>5.2f} {int(np.sum(relative < 1 - 1e-9))}-"
                             f"{int(np.sum(relative > 1 + 1e-9))}")
            candidates, rejected, wrong = counts.tolist()
            print(f"{map_name:<10}{roadmap.node_count:>6}{np.median(dijkstra) * 1e3:>7.2f} | " + " | ".join(cells)
                  + f" | {rejected / max(candidates, 1):.1%} of {candidates} ({wrong} winners)", flush=True)
            shares = cycles / max(cycles.sum(), 1)
            print(f"{'':<16}FIFO's time by phase: " + ", ".join(f"{name} {share:.0%}" for name, share in zip(PHASES, shares)))
    for name in orders:
        ratio, where = worst[name]
        print(f"{name}: brm <= {SCALE_RATIO:g}x Dijkstra at every size: {'met' if ratio <= SCALE_RATIO else 'NOT met'}"
              f" (largest {ratio:.1f}x, {where})")
    if args.figure and measured:
        orders_figure(measured, args.figure, orders)
    print(f"load average {load()} (1, 5, 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
