"""The bag of test_bag_replay.py replayed at the recorded rate (1x) reproduces the recorded plans and beliefs.

What is replayed and compared, and why, is in test_bag_replay.py (the helpers
are imported from it). This test is a file of its own because it mostly waits:
the player keeps the bag's ~40 s of simulated time, and under ``pytest -n``
(``--dist loadfile``) a file is the unit a worker takes, so the other workers
run other files meanwhile (test/conftest.py schedules it among the first).
"""
from test_bag_replay import check_beliefs, check_planning, recorded, replay  # noqa: F401 (recorded: a fixture)


def test_replay_reproduces_the_recorded_plans_and_beliefs(recorded):  # noqa: F811
    replayed, info = replay(rate=1.0)
    check_planning(replayed, recorded, info)
    check_beliefs(replayed, recorded, info)
