"""Failure rates of the office plans under each fault set: does planning in belief space fail less often?

The plans (BRM, PRM shortest path, min-max) are made once, as in
:mod:`.office_experiment`; each is then executed ``runs`` times under every
fault set of :data:`.fault_sets.FAULT_SETS` (and ``dropout-replanned``: the
dropout set with plans made without the dead beacon, the planner's answer once
``/beacons`` drops it), the follower steering on the
localizer's belief (so a robot that is wrong about where it is drives
somewhere else, and wall contact ends the run ``collided``), for each
localizer variant asked (gated: the shipped χ² gate; plain: no gate; nlos:
gated and NLOS-aware on the map).

    python -m brm_ros.demo.fault_experiment [--runs 40] [--sets none nlos ...] [--localizers gated plain nlos]
        [--methods brm shortest minmax] [--world office|indoor] [--out out/fault_experiment]

prints one row per (fault set, localizer, method) and writes ``failures.csv``,
``failures.md`` (the same as Markdown tables, full and compact), ``runs.csv`` and
``failures.png`` (failure rate per method and fault set).
Run i of every method and set uses seed i.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from brm_ros.planning.plotting import METHOD_COLOURS
from . import office_experiment
from .fault_sets import DROPOUT, FAULT_SETS, LOCALIZERS

#: Steering of every run here: on the belief (the closed loop a real robot runs).
STEERING = "belief"
#: The dead-beacon scenario end to end: the dropout set, planned again without the dead beacon (what the
#: planner does when ``/beacons`` drops it, e.g. after the localizer's diagnostics named it).
REPLANNED = "dropout-replanned"
SETS = (*FAULT_SETS, REPLANNED)


def run_all(runs: int, sets: Sequence[str], localizers: Sequence[str], methods: Sequence[str],
            workers: int = 2, say=print) -> list[dict]:
    """Rows of :func:`office_experiment.summarise` with ``faults`` and ``localizer`` added, and the run rows.

    Returns
    -------
    rows : list of dict
        One per (set, localizer, method).
    run_rows : list of dict
        One per execution, with ``localizer`` added.
    """
    plans = office_experiment.plan_methods(methods)
    replanned = (office_experiment.plan_methods(methods, drop_beacons=[DROPOUT["faults.dropout_beacon"]])
                 if REPLANNED in sets else None)
    rows, run_rows = [], []
    for name in sets:
        faults, these_plans = ("dropout", replanned) if name == REPLANNED else (name, plans)
        for localizer in localizers:
            clock = time.perf_counter()
            experiment = office_experiment.run(runs, workers, methods, say=lambda text: None, faults=faults,
                                               steer_on=STEERING, localizer_variant=localizer, plans=these_plans)
            for row in office_experiment.summarise(experiment):
                rows.append({"faults": name, "localizer": localizer, **row})
            run_rows += [{**r, "localizer": localizer} for r in office_experiment.run_rows(experiment)]
            say(f"  {name} / {localizer}: {time.perf_counter() - clock:.0f} s")
    return rows, run_rows


def failure_rate(row: dict) -> float:
    """(collided + lost) / runs."""
    return (row["collided"] + row["lost"]) / row["runs"]


def format_failures(rows: list[dict]) -> str:
    """The failure table as text."""
    lines = [f"{'faults':<17} {'localizer':<9} {'method':<9} {'arrived':>8} {'collided':>8} {'lost':>5} "
             f"{'failed':>7} {'pred. σ':>8} {'rms err':>8} {'ratio':>6} {'loc. σ':>7} {'med. NEES':>9}"]
    for r in rows:
        lines.append(f"{r['faults']:<17} {r['localizer']:<9} {r['method']:<9} {r['arrived']:>4}/{r['runs']:<3} "
                     f"{r['collided']:>8} {r['lost']:>5} {100 * failure_rate(r):>6.0f}% "
                     f"{r['predicted_sigma_m']:>8.3f} {r['rms_error_m']:>8.3f} {r['ratio']:>6.2f} "
                     f"{r['localizer_sigma_m']:>7.3f} {r['median_nees']:>9.2f}")
    lines.append("failed = collided + lost (lost: not collided, > 1 m from the goal or the truth outside the final "
                 "belief's 3σ); ratio = predicted σ / rms |true − believed| at the end; NEES 3 dof (χ²₃ median 2.37)")
    return "\n".join(lines)


def format_markdown(rows: list[dict]) -> str:
    """The failure table as a Markdown table (what the README shows)."""
    lines = ["| faults | localizer | method | arrived | collided | lost | failed | pred. σ [m] | rms err [m] | "
             "ratio | loc. σ [m] | median NEES |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['faults']} | {r['localizer']} | {r['method']} | {r['arrived']}/{r['runs']} | "
                     f"{r['collided']} | {r['lost']} | {100 * failure_rate(r):.0f} % | {r['predicted_sigma_m']:.3f} | "
                     f"{r['rms_error_m']:.3f} | {r['ratio']:.2f} | {r['localizer_sigma_m']:.3f} | "
                     f"{r['median_nees']:.2f} |")
    return "\n".join(lines) + "\n"


def format_compact(rows: list[dict]) -> str:
    """One Markdown row per (fault set, localizer): failed % (collided / lost) and median NEES of each method."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    keys = list(dict.fromkeys((r["faults"], r["localizer"]) for r in rows))
    by = {(r["faults"], r["localizer"], r["method"]): r for r in rows}
    header = "| faults | localizer | " + " | ".join(f"{m} failed (coll. / lost)" for m in methods) + " | " + \
        " | ".join(f"{m} ratio, NEES" for m in methods) + " |"
    lines = [header, "| --- | --- | " + " | ".join(["---:"] * 2 * len(methods)) + " |"]
    for faults, localizer in keys:
        cells = []
        for m in methods:
            r = by.get((faults, localizer, m))
            cells.append("" if r is None else f"{100 * failure_rate(r):.0f} % ({r['collided']} / {r['lost']})")
        for m in methods:
            r = by.get((faults, localizer, m))
            cells.append("" if r is None else f"{r['ratio']:.2f}, {r['median_nees']:.1f}")
        lines.append(f"| {faults} | {localizer} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_failures(path: Path, rows: list[dict], localizer: str = "gated") -> None:
    """Stacked bars: collided and lost share per method, grouped by fault set, for one localizer."""
    import matplotlib.pyplot as plt

    chosen = [r for r in rows if r["localizer"] == localizer]
    sets = list(dict.fromkeys(r["faults"] for r in chosen))
    methods = list(dict.fromkeys(r["method"] for r in chosen))
    width = 0.8 / max(len(methods), 1)
    figure, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(sets)) + 2.0, 4.2), layout="constrained")
    for j, method in enumerate(methods):
        by_set = {r["faults"]: r for r in chosen if r["method"] == method}
        x = np.arange(len(sets)) + (j - (len(methods) - 1) / 2) * width
        collided = np.array([by_set[s]["collided"] / by_set[s]["runs"] for s in sets])
        lost = np.array([by_set[s]["lost"] / by_set[s]["runs"] for s in sets])
        colour = METHOD_COLOURS.get(method, "k")
        ax.bar(x, collided, width, color=colour, edgecolor="k", hatch="//", gid=f"{method}:collided",
               label=f"{method}: collided")
        ax.bar(x, lost, width, bottom=collided, color=colour, alpha=0.45, edgecolor="k", gid=f"{method}:lost",
               label=f"{method}: lost")
    ax.set_xticks(np.arange(len(sets)), sets)
    ax.set_ylim(0, 1)
    ax.set_ylabel("share of runs")
    runs = chosen[0]["runs"] if chosen else 0
    world = chosen[0].get("world", "office") if chosen else "office"
    ax.set_title(f"{world.capitalize()} closed loop under faults: failures per method ({runs} runs each, steering on the "
                 f"belief, {localizer} localizer)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, axis="y")
    figure.savefig(path, dpi=100)
    plt.close(figure)


def read_failures(path) -> list[dict]:
    """Rows of a ``failures.csv`` with their numbers as numbers (to redraw or re-tabulate)."""
    import csv

    integers = ("arrived", "runs", "collided", "lost", "planned_readings")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        for key, value in row.items():
            if key in integers:
                row[key] = int(value)
            elif key not in ("world", "faults", "localizer", "method"):
                row[key] = float(value)
    return rows


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sets", nargs="+", default=list(SETS), choices=list(SETS),
                        help=f"fault sets; {REPLANNED}: dropout with plans made without the dead beacon")
    parser.add_argument("--localizers", nargs="+", default=["gated"], choices=list(LOCALIZERS))
    parser.add_argument("--methods", nargs="+", default=list(office_experiment.METHODS))
    parser.add_argument("--out", default="out/fault_experiment")
    parser.add_argument("--world", default="office", choices=["office", "indoor"],
                        help="office map (default) or the paper's indoor experiment (brm and shortest)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    say = lambda text: print(text, file=sys.stderr)   # noqa: E731
    if args.world == "indoor":
        from .indoor_faults import run_indoor

        methods = tuple(m for m in args.methods if m in ("brm", "shortest", "minmax"))
        rows = run_indoor(args.runs, args.sets, args.localizers, methods, args.workers, say=say)
    else:
        rows, run_rows = run_all(args.runs, args.sets, args.localizers, args.methods, args.workers, say=say)
        office_experiment.write_csv(out / "runs.csv", run_rows)
    office_experiment.write_csv(out / "failures.csv", rows)
    (out / "failures.md").write_text(format_markdown(rows) + "\n" + format_compact(rows), encoding="utf-8")
    plot_failures(out / "failures.png", rows, args.localizers[0])
    print(format_failures(rows))
    print(f"({time.perf_counter() - clock:.0f} s; {out}/failures.csv{', runs.csv' if args.world == 'office' else ''}"
          ", failures.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
