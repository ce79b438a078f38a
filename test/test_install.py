"""A non-editable install finds its config: the wheel ships it, and ``brm-plan`` runs from anywhere.

The wheel is built offline from a copy of the project, installed with
``pip install --no-deps`` into a fresh virtual environment outside the source
tree, and its ``brm-plan --json`` console script is run from a folder outside
the tree. The fresh environment borrows numpy, scipy, ... from the one running
the tests through a ``.pth`` file (no network); that environment's editable
install of brm_ros is not visible there (a ``.pth`` line adds a folder to
``sys.path`` but does not run the ``.pth`` files inside it).
"""
from __future__ import annotations

import json
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from brm_ros.cli.plan import run as run_plan_in_this_process
from brm_ros.resources import config_directory, config_file
from packaging_fixtures import (CONFIG_FILES, LAUNCH_FILES, REPO, build_wheel, copy_compiled_kernels, copy_project,
                                environment_without_project, require_build_tools, run_checked)

START = (3.0, 12.0)
GOAL = (37.0, 12.0)
#: A plan on the office map takes about two seconds; this only keeps a hang from blocking the suite.
RUN_TIMEOUT_S = 180.0


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    require_build_tools()
    root = tmp_path_factory.mktemp("wheel")
    return build_wheel(copy_project(root / "project"), root / "dist")


@pytest.fixture(scope="module")
def installed_venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed (``pip install --no-deps``), no access to the checkout.

    The venv is made without pip of its own (ensurepip takes ~5 CPU-seconds): ``python -m pip`` there runs
    this environment's pip, borrowed with the other dependencies, and installs into the venv it runs in.
    """
    venv = tmp_path_factory.mktemp("installed") / "venv"
    run_checked([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=venv.parent)
    python = venv / "bin" / "python"
    site_packages = Path(run_checked([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                     cwd=venv.parent).stdout.strip())
    borrowed = [p for p in site.getsitepackages() + [site.getusersitepackages()] if Path(p).is_dir()]
    (site_packages / "borrowed_dependencies.pth").write_text("".join(f"{p}\n" for p in borrowed))
    run_checked([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "--quiet", str(wheel)],
                cwd=venv.parent)
    # The installed kernels load the checkout's compiled ones when it has them (~14 CPU-s of compiling
    # otherwise, which every fresh clone's suite pays in the checkout anyway).
    copy_compiled_kernels(site_packages, align_source_times=True)
    return venv


def test_the_checkout_reads_its_own_config_folder():
    assert config_directory() == REPO / "config"
    assert config_file("maps/office.yaml") == REPO / "config" / "maps" / "office.yaml"
    with pytest.raises(ValueError, match="relative to the config folder"):
        config_file(REPO / "config" / "brm_planner.yaml")


def test_wheel_ships_the_config_as_package_data_and_share_files_for_ament(wheel):
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        data = "brm_ros-0.1.0.data/data/share"
        for relative in CONFIG_FILES:
            source = (REPO / "config" / relative).read_bytes()
            for shipped in (f"brm_ros/_config/{relative}", f"{data}/brm_ros/config/{relative}"):
                assert shipped in names, shipped
                assert archive.read(shipped) == source, shipped
        for name in LAUNCH_FILES:
            assert archive.read(f"{data}/brm_ros/launch/{name}") == (REPO / "launch" / name).read_bytes()
        assert f"{data}/brm_ros/package.xml" in names
        assert f"{data}/ament_index/resource_index/packages/brm_ros" in names
    # What the tests rely on is really there: the office world, three params files, two launch files.
    assert {"brm_planner.yaml", "brm_sim.yaml", "brm_localizer.yaml", "maps/office.yaml", "maps/office.pgm",
            "maps/office_beacons.yaml"} <= set(CONFIG_FILES)
    assert LAUNCH_FILES == ["brm_closed_loop.launch.py", "brm_nav2.launch.py", "brm_planner.launch.py"]


def _where_the_install_looks(venv: Path, cwd: Path, **env: str) -> tuple[Path, Path]:
    """(brm_ros package folder, config folder) as the installed copy resolves them."""
    probe = "import brm_ros, brm_ros.resources as r; print(brm_ros.__file__); print(r.config_directory())"
    result = run_checked([str(venv / "bin" / "python"), "-c", probe], cwd=cwd, timeout=RUN_TIMEOUT_S,
                         env=environment_without_project(**env))
    package_file, config = result.stdout.strip().splitlines()
    return Path(package_file).parent, Path(config)


def test_installed_brm_plan_runs_the_bundled_default_from_outside_the_tree(installed_venv, tmp_path, capsys):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    package, config = _where_the_install_looks(installed_venv, outside)
    assert package.is_relative_to(installed_venv) and package.name == "brm_ros"
    assert config == package / "_config"          # no ament index here: the package data
    ament_package, ament_config = _where_the_install_looks(installed_venv, outside,
                                                          AMENT_PREFIX_PATH=str(installed_venv))
    assert ament_package == package
    assert ament_config == installed_venv / "share" / "brm_ros" / "config"

    result = subprocess.run([str(installed_venv / "bin" / "brm-plan"), "--json"], cwd=outside, capture_output=True,
                            text=True, timeout=RUN_TIMEOUT_S, env=environment_without_project())
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    waypoints = np.asarray(plan["waypoints"])
    assert waypoints.ndim == 2 and waypoints.shape[1] == 3 and len(waypoints) >= 2
    np.testing.assert_allclose(waypoints[0, :2], START, atol=1e-9)
    np.testing.assert_allclose(waypoints[-1, :2], GOAL, atol=1e-9)
    assert np.asarray(plan["covariances"]).shape == (len(waypoints), 3, 3)
    assert plan["complete"] and plan["roadmap"]["nodes"] == 400
    assert not list(outside.iterdir()), "brm-plan --json wrote files"

    # Same files, same code: the installed copy plans what the checkout plans.
    capsys.readouterr()
    assert run_plan_in_this_process(["--json"]) == 0
    checkout_plan = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(waypoints, checkout_plan["waypoints"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(plan["goal_covariance"], checkout_plan["goal_covariance"], rtol=1e-9, atol=1e-15)
