"""benchmarks/bench_search_orders.py rewrites the shipped label loop: its rewrites must still apply to it.

The benchmark measures issue 22's other search orders on copies of the
compiled loop with the queue rule replaced (documented in doc/benchmarks.md).
A change of the kernel that its text substitutions no longer match would only
show when someone runs the benchmark; here it fails at once. Nothing is
compiled (numba compiles a kernel on its first call).
"""
import ast
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba", reason="the compiled kernels need numba")
BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import bench_search_orders
        yield bench_search_orders
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.mark.parametrize("name", ["best_first", "bucket_order", "move_to_back", "slf", "pape", "fifo_bound_count",
                                  "fifo_phases"])
def test_each_rewrite_applies_once_and_gives_valid_python(bench, name):
    source = bench.rewritten_source(name)
    ast.parse(source)
    assert source != bench.inspect.getsource(bench.label_loop)


def test_a_rewrite_that_does_not_match_fails_loudly(bench, monkeypatch):
    monkeypatch.setitem(bench.VARIANTS, "broken", [("this text is not in the kernel", "")])
    with pytest.raises(RuntimeError, match="the shipped kernel changed"):
        bench.rewritten_source("broken")


def test_the_queue_rule_is_what_each_order_replaces(bench):
    """best_first pops a heap, move_to_back re-appends, slf and pape push to the front, the counting variants keep
    FIFO's queue."""
    assert "heap_pop(" in bench.rewritten_source("best_first")
    assert "np.floor(np.log2(new_value))" in bench.rewritten_source("bucket_order")
    assert "line_nodes[line_end], line_recs[line_end] = target" in bench.rewritten_source("move_to_back")
    for name in ("slf", "pape"):                       # both push to the front of FIFO's ring buffer
        assert "head = (head - 1) % count" in bench.rewritten_source(name)
    assert "if size_q > 0 and new_value < value[queue[head]]:" in bench.rewritten_source("slf")
    assert "if queued_before[target]:" in bench.rewritten_source("pape")
    assert "queued_before[target] = True" in bench.rewritten_source("pape")
    for name in ("fifo_bound_count", "fifo_phases"):
        assert bench.POP in bench.rewritten_source(name).replace("        _then = cycle_counter()\n", "")
