"""The bag of test_bag_replay.py replayed at the recorded rate (1x) reproduces the recorded plans and beliefs.

What is replayed and compared, and why, is in test_bag_replay.py (the helpers
are imported from it). This test is a file of its own because it mostly waits:
the player keeps the bag's ~40 s of simulated time, and under ``pytest -n``
(``--dist loadfile``) a file is the unit a worker takes, so the other workers
run other files meanwhile (test/conftest.py schedules it among the first).
"""
from test_bag_replay import check_beliefs, check_planning, load_recorded, replay


def test_replay_reproduces_the_recorded_plans_and_beliefs():
    recorded = load_recorded()
    replayed, info = replay(rate=1.0)
    check_planning(replayed, recorded, info)
    check_beliefs(replayed, recorded, info)
