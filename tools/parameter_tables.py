#!/usr/bin/env python3
"""Write ``doc/parameters.md`` from the parameter schema (``brm_ros/parameters``).

Run from anywhere after changing a declaration::

    python3 tools/parameter_tables.py            # writes doc/parameters.md
    python3 tools/parameter_tables.py --check    # exit 1 if the file is out of date (test/test_parameters.py does this)
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from brm_ros.nodes.parameter_docs import parameters_markdown

#: The generated file.
OUTPUT = Path(__file__).resolve().parent.parent / "doc" / "parameters.md"


def main(argv=None) -> int:
    """Write or check the file; the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 when out of date")
    parser.add_argument("--output", type=Path, default=OUTPUT, help="file to write or check")
    args = parser.parse_args(argv)
    text = parameters_markdown()
    if args.check:
        current = args.output.read_text(encoding="utf-8") if args.output.is_file() else ""
        if current != text:
            print(f"{args.output} is out of date: run tools/parameter_tables.py", file=sys.stderr)
            return 1
        return 0
    args.output.write_text(text, encoding="utf-8")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
