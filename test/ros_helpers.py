"""Helpers shared by the tests that run ROS nodes in one process (private Context, an executor, no sleeps)."""
import time


def spin_until(executor, condition, timeout_s: float, what=None, period_s: float = 0.02) -> bool:
    """Spin ``executor`` until ``condition()`` holds; False after ``timeout_s`` (AssertionError if ``what``).

    The timeout only turns a hang into a failure; no test asserts how long anything took.
    """
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            if what is not None:
                raise AssertionError(f"{what} not met within {timeout_s} s")
            return False
        executor.spin_once(timeout_sec=period_s)
    return True
