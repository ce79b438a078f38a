"""The suite's kernel warm-up (test/kernel_warmup.py): when it runs, and that a worker waits for it."""
import os
import subprocess
import sys
import threading
import time

import pytest

import kernel_warmup

fcntl = pytest.importorskip("fcntl", reason="the warm-up's file locks are POSIX (fcntl); without them it never runs")


def _tree(root):
    """A tree with every kernel module of kernel_warmup.KERNEL_MODULES (empty files)."""
    for relative in kernel_warmup.KERNEL_MODULES:
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("")
    return root


def _index(root, relative, mtime):
    source = root / relative
    index = source.parent / "__pycache__" / f"{source.stem}.kernel-12.py311.nbi"
    index.parent.mkdir(exist_ok=True)
    index.write_bytes(b"")
    os.utime(index, (mtime, mtime))


def test_the_cache_is_warm_only_when_every_kernel_module_has_an_index_newer_than_its_source(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    root = _tree(tmp_path)
    assert not kernel_warmup.cache_looks_warm(root)                 # a fresh clone: no index at all
    later = time.time() + 100
    for relative in kernel_warmup.KERNEL_MODULES:
        _index(root, relative, later)
    assert kernel_warmup.cache_looks_warm(root)
    edited = root / kernel_warmup.KERNEL_MODULES[-1]                # a kernel edited after its last compile
    os.utime(edited, (later + 10, later + 10))
    assert not kernel_warmup.cache_looks_warm(root)
    _index(root, kernel_warmup.KERNEL_MODULES[-1], later + 20)      # ... and compiled again
    assert kernel_warmup.cache_looks_warm(root)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert not kernel_warmup.cache_looks_warm(root)                 # cannot tell: says cold


def test_a_worker_waits_until_the_process_holding_the_lock_has_exited(tmp_path, monkeypatch):
    lock = tmp_path / "part.lock"
    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        # The child inherits the locked file (as a warm-up process does) and holds it until told to exit.
        child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE,
                                 pass_fds=(handle.fileno(),))
    monkeypatch.setenv(kernel_warmup.LOCKS_VARIABLE, str(lock))
    waiter = threading.Thread(target=kernel_warmup.wait, daemon=True)
    try:
        waiter.start()
        waiter.join(0.5)
        assert waiter.is_alive()                # the lock is held (by the child only: ours is closed)
    finally:
        child.stdin.close()
        child.wait(30)
    waiter.join(30)
    assert not waiter.is_alive()
    monkeypatch.setenv(kernel_warmup.LOCKS_VARIABLE, str(tmp_path / "gone.lock"))
    kernel_warmup.wait()                        # a lock file that is gone: nothing to wait for
