"""1,000 rapid ~/plan calls while the map is being replaced: every call answered, no crash, no hang."""
import time

from nav_msgs.srv import GetPlan
from std_msgs.msg import Header

from brm_ros.nodes.planner.node import SERVICE_QOS
from brm_ros.planning.world.occupancy_map import OccupancyMap
from msg_adapters import map_to_occupancy_grid
from test_planner_state import GOAL, START, corridor_grid
from test_planner_node import BUILD_TIMEOUT, DISCOVERY_TIMEOUT, plan_request, start_system  # noqa: F401 (a fixture)

CALLS = 1000
BATCH = 200
#: (request, answer has a path), cycled: two plannable queries and eight kinds of quick failure
#: (occupied or outside goal, start outside the map, other frames, NaN).
KINDS = (
    (plan_request(GOAL, START), True),
    (plan_request([10.0, 7.0], START), False),
    (plan_request(GOAL, START, goal_frame="odom"), False),
    (plan_request(GOAL, [-1.0, 3.5, 0.0]), False),
    (plan_request([float("nan"), 3.5], START), False),
    (plan_request([27.0, 2.0], [3.0, 12.0, 0.0]), True),
    (plan_request([40.0, 3.5], START), False),
    (plan_request(GOAL, START, start_frame="base_link"), False),
    (plan_request([10.0, 7.0], [3.0, 12.0, 0.0]), False),
    (plan_request(GOAL, [2.0, float("inf"), 0.0]), False),
)


def test_a_thousand_rapid_calls_while_the_map_is_replaced(start_system):
    # The shortest-path search keeps each call cheap; what is tested is the node's concurrency.
    system = start_system(**{"search.method": "shortest", "publish_markers": False})
    system.publish_world()
    planner, probe = system.planner, system.probe
    client = probe.node.create_client(GetPlan, "/brm_planner/plan", qos_profile=SERVICE_QOS)
    system.spin_until(client.service_is_ready, DISCOVERY_TIMEOUT, "burst client")

    served_while_building = []
    plan = planner.state.plan

    def recording_plan(request):
        served_while_building.append(planner.state.keeper.status().building is not None)
        return plan(request)
    planner.state.plan = recording_plan

    maps = [map_to_occupancy_grid(OccupancyMap(grid, 0.1, (0.0, 0.0, 0.0), "map"), Header(frame_id="map"))
            for grid in (corridor_grid(block_south=True), corridor_grid(), corridor_grid(block_north=True))]
    futures, expected, answered = [], [], []
    clock = time.monotonic()
    for batch in range(CALLS // BATCH):
        for i in range(BATCH):
            request, has_path = KINDS[i % len(KINDS)]
            future = client.call_async(request)
            future.add_done_callback(answered.append)
            futures.append(future)
            expected.append(has_path)
        probe.map_pub.publish(maps[batch % len(maps)])          # replaced while calls are outstanding
        outstanding = len(futures) - BATCH // 2
        system.spin_until(lambda: len(answered) >= outstanding, 120.0, "half of the batch")
    system.spin_until(lambda: len(answered) == CALLS, 120.0, "every call answered")
    elapsed = time.monotonic() - clock

    answers = [f.result().plan for f in futures]
    assert all(answer is not None for answer in answers)
    for answer, has_path in zip(answers, expected):
        assert (len(answer.poses) >= 2) == has_path
    assert planner.state.keeper.status().requested >= 3                # the map was replaced during the burst
    assert any(served_while_building), "no call was served while a roadmap was being built"
    assert sum(planner.outcomes.values()) == CALLS
    assert planner.outcomes["OK"] == sum(expected)
    # still alive and consistent afterwards
    system.spin_until(lambda: planner.state.keeper.status().idle, BUILD_TIMEOUT, "last rebuild")
    assert len(system.call(GOAL).poses) >= 2
    print(f"{CALLS} calls in {elapsed:.1f} s, {sum(served_while_building)} served during a rebuild, "
          f"{planner.state.keeper.status().requested} roadmaps requested")
