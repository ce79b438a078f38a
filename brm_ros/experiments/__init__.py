"""The paper's experiments (Prentice & Roy 2009, §9), one module each; run by ``brm-experiments``.

Each module has ``NAME``, ``TITLE``, ``config(quick, seed, layouts, runs)``
and ``run(config, executor, out_dir) -> runner.Report``.
"""
from . import campus, indoor, noise, sensor_range, speed

EXPERIMENTS = {
    noise.NAME: noise,
    sensor_range.NAME: sensor_range,
    speed.NAME: speed,
    indoor.NAME: indoor,
    campus.NAME: campus,
}

__all__ = ["EXPERIMENTS"]
