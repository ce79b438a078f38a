"""The office Monte Carlo script: reproducible runs, both methods reach the goal."""
import numpy as np

from brm_ros.demo import office_experiment


def test_two_runs_per_method_arrive_and_are_reproducible():
    plans, executions = office_experiment.run(runs=2, workers=1, say=lambda text: None)
    assert set(plans) == {"brm", "shortest"} and len(executions) == 4
    assert all(e.arrived and e.goal_distance < 0.3 for e in executions)
    rows = {r["method"]: r for r in office_experiment.summarise(plans, executions)}
    # The plan that BRM prefers is predicted to end better localised (what the search optimised).
    assert rows["brm"]["predicted_sigma_m"] < rows["shortest"]["predicted_sigma_m"]
    again = office_experiment.execute("brm", plans["brm"].waypoints, executions[0].seed)
    first = next(e for e in executions if e.method == "brm" and e.seed == executions[0].seed)
    assert again.final_error == first.final_error
    np.testing.assert_array_equal(again.truth, first.truth)
