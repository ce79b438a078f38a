"""``brm-experiments``: reproduce the paper's experiments (figures, tables, benchmarks).

One sub-command per experiment; each writes CSV + PNG into ``--out`` (default
``out/experiments/<name>``) and prints its summary table. Trials run in
parallel on local processes (``--workers N``) or on a Dask cluster
(``--dask ADDRESS``, optional ``dask`` extra); every trial is seeded from
(``--seed``, trial index), so the numbers do not depend on where they ran.

    brm-experiments noise  [--quick] [--out DIR] [--workers N | --dask tcp://host:8786] [--seed S]
    brm-experiments range | speed | indoor | campus | all
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Optional, Sequence

from ..experiments import EXPERIMENTS
from ..experiments.runner import open_executor


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="brm-experiments",
        description="Reproduce the Belief Roadmap paper's experiments (Prentice & Roy 2009, §9).")
    commands = parser.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    for name, module in [*EXPERIMENTS.items(), ("all", None)]:
        help_text = "every experiment in turn" if module is None else module.TITLE
        sub = commands.add_parser(name, help=help_text, description=help_text)
        sub.add_argument("--out", metavar="DIR",
                         help="output folder (default out/experiments/<name>; for 'all': the parent folder)")
        sub.add_argument("--quick", action="store_true", help="a small size for tests (seconds)")
        sub.add_argument("--workers", type=int, metavar="N",
                         help="local worker processes (default: CPU count; 1 = in this process)")
        sub.add_argument("--dask", metavar="ADDRESS",
                         help="run the trials on a Dask distributed scheduler (needs the 'dask' extra)")
        sub.add_argument("--seed", type=int, default=2009, help="experiment seed (default 2009)")
        if module is None or getattr(module, "HAS_LAYOUTS", True):
            sub.add_argument("--layouts", type=int, metavar="N", help="override the number of layouts/maps")
            sub.add_argument("--runs", type=int, metavar="R", help="override the executions per plan")
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    names = list(EXPERIMENTS) if args.experiment == "all" else [args.experiment]
    started = time.perf_counter()
    try:
        with open_executor(args.workers, args.dask) as executor:
            for name in names:
                module = EXPERIMENTS[name]
                if args.out is None:
                    out_dir = os.path.join("out", "experiments", name)
                else:
                    out_dir = os.path.join(args.out, name) if args.experiment == "all" else args.out
                cfg = module.config(quick=args.quick, seed=args.seed, layouts=getattr(args, "layouts", None),
                                    runs=getattr(args, "runs", None))
                report = module.run(cfg, executor, out_dir)
                print(f"## {name}: {module.TITLE}\n")
                print(report.table)
                print("files: " + ", ".join(report.files))
                print(f"time: {report.elapsed_s:.1f} s\n", flush=True)
    except RuntimeError as error:
        print(f"brm-experiments: error: {error}", file=sys.stderr)
        return 2
    if len(names) > 1:
        print(f"total time: {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
