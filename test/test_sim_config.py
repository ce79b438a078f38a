"""Parameters files: the three nodes read one model file, and every key is known."""
import numpy as np
import pytest

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.parameters.files import load_parameters
from brm_ros.localization.settings import localizer_parameter_defaults, localizer_settings_from
from brm_ros.sim.settings import config_directory, resolve_config_path, sim_parameter_defaults, sim_settings_from

CONFIG = config_directory()
FILES = {"brm_planner": "brm_planner.yaml", "brm_sim": "brm_sim.yaml", "brm_localizer": "brm_localizer.yaml"}
MODEL_FILE = CONFIG / "brm_model.yaml"


def model_keys(params):
    return {key: value for key, value in params.items() if key.startswith(("motion.", "range."))}


def test_every_node_reads_its_model_from_the_one_shared_file():
    model = load_parameters(MODEL_FILE, "any_node")                 # the "/**" section applies to every node
    assert model and set(model) == set(model_keys(model)), set(model) - set(model_keys(model))
    for node, name in FILES.items():
        assert not model_keys(load_parameters(CONFIG / name, node)), f"{name} repeats model parameters"
        assert model_keys(load_node_parameters(node)) == model, node


@pytest.mark.parametrize("node, defaults, parse", [
    ("brm_sim", sim_parameter_defaults, sim_settings_from),
    ("brm_localizer", localizer_parameter_defaults, localizer_settings_from),
])
def test_shipped_files_parse_and_repeat_the_code_defaults(node, defaults, parse):
    params = load_node_parameters(node)
    parse(params)                                   # every key is known and valid
    code = defaults()
    assert set(params) == set(code), set(params) ^ set(code)
    for key, value in params.items():
        assert np.array_equal(np.asarray(value, dtype=object), np.asarray(code[key], dtype=object)), key


def test_the_shipped_world_files_exist():
    settings = sim_settings_from({})
    assert resolve_config_path(settings.map_yaml).is_file()
    assert resolve_config_path(settings.beacons_yaml).is_file()
    assert resolve_config_path("") is None


@pytest.mark.parametrize("params, match", [
    ({"control_rate": 0.0}, "control_rate"),
    ({"odometry_rate": 3.0}, "odometry_rate"),       # does not divide 10 Hz
    ({"range_rate": 20.0}, "range_rate"),            # faster than the control
    ({"steer_on": "magic"}, "steer_on"),
    ({"initial_pose": [1.0, 2.0]}, "initial_pose"),
    ({"initial_pose_variance": [0.1, -0.1, 0.0]}, "initial_pose_variance"),
    ({"controller.speed": -1.0}, "controller.speed"),
    ({"motion.down_floor": -1.0}, "motion.down_floor"),
    ({"seed": 1.5}, "seed"),
    ({"simulated_time": "yes"}, "simulated_time"),
    ({"no_such_parameter": 1}, "no_such_parameter"),
])
def test_bad_sim_parameters_are_named(params, match):
    with pytest.raises(ValueError, match=match):
        sim_settings_from(params)


@pytest.mark.parametrize("params, match", [
    ({"gate": -1.0}, "gate"),
    ({"initial_covariance": [1.0, -1.0, 1.0]}, "initial_covariance"),
    ({"initial_covariance": [1.0, 2.0]}, "initial_covariance"),
    ({"sensor_reliability": "sometimes"}, "sensor_reliability"),
    ({"range.std_offset": 0.0}, "range.std_offset"),
])
def test_bad_localizer_parameters_are_named(params, match):
    with pytest.raises(ValueError, match=match):
        localizer_settings_from(params)


def test_rates_become_whole_periods_and_full_covariances_are_accepted():
    settings = sim_settings_from({"control_rate": 20, "odometry_rate": 10, "range_rate": 4})
    assert (settings.odometry_every, settings.range_every) == (2, 5)
    full = [0.1, 0.01, 0.0, 0.01, 0.2, 0.0, 0.0, 0.0, 0.05]
    np.testing.assert_allclose(localizer_settings_from({"initial_covariance": full}).initial_covariance,
                               np.reshape(full, (3, 3)))
