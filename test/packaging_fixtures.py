"""Helpers of the install tests: a clean copy of the project, a wheel, a colcon-style install.

Everything is built offline from the environment running the tests (its
setuptools and wheel, ``--no-build-isolation``, ``--no-index``), in temporary
folders: the source tree is never written to.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Mapping, Optional, Sequence

import pytest

REPO = Path(__file__).resolve().parents[1]
#: What setup.py reads (an sdist's content): the packages, config/, launch/ and the ROS files.
PROJECT_ENTRIES = ["setup.py", "setup.cfg", "pyproject.toml", "package.xml", "README.md", "resource", "config",
                   "launch", "brm_ros", "msg_adapters"]
#: The config files every install must ship, relative to config/.
CONFIG_FILES = sorted(str(p.relative_to(REPO / "config")) for p in (REPO / "config").rglob("*")
                      if p.is_file() and p.suffix in (".yaml", ".pgm"))
LAUNCH_FILES = sorted(p.name for p in (REPO / "launch").glob("*.launch.py"))
#: Building a package takes seconds; this only keeps a broken build from hanging the suite.
BUILD_TIMEOUT_S = 240.0


def require_build_tools() -> None:
    """Skip unless setuptools and wheel are importable (the ``[test]`` extra installs both)."""
    missing = [name for name in ("setuptools", "wheel") if importlib.util.find_spec(name) is None]
    if missing:
        pytest.skip(f"building the package offline needs {' and '.join(missing)} in this environment "
                    "(pip install -e '.[test]' installs them)")


def copy_project(destination: Path) -> Path:
    """Copy the files the build reads into ``destination``; returns it.

    A copy, so that the build's ``build/`` and ``*.egg-info`` never land in the
    checkout and no stale ``build/`` of the checkout leaks into the package.
    """
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    destination.mkdir(parents=True, exist_ok=True)
    for name in PROJECT_ENTRIES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, destination / name, ignore=ignore)
        else:
            shutil.copy2(source, destination / name)
    return destination


def run_checked(command: Sequence[str], *, cwd: Path, timeout: float = BUILD_TIMEOUT_S,
                env: Optional[Mapping[str, str]] = None) -> subprocess.CompletedProcess:
    """Run a command; on failure, fail the test with its output."""
    result = subprocess.run(list(command), cwd=cwd, env=None if env is None else dict(env), capture_output=True,
                            text=True, timeout=timeout)
    if result.returncode != 0:
        pytest.fail(f"{' '.join(map(str, command))} exited with {result.returncode}\n"
                    f"--- stdout\n{result.stdout[-4000:]}\n--- stderr\n{result.stderr[-4000:]}")
    return result


def build_wheel(project: Path, out_dir: Path) -> Path:
    """``pip wheel`` the project copy, offline; returns the wheel file."""
    run_checked([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                 "--quiet", "--wheel-dir", str(out_dir), str(project)], cwd=project)
    wheels = sorted(out_dir.glob("brm_ros-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def install_like_colcon(project: Path, build: Path, prefix: Path) -> Path:
    """Install the project into ``prefix`` with the command colcon's ament_python build runs.

    ``setup.py egg_info build install --single-version-externally-managed``,
    scripts in ``lib/brm_ros`` (where ``ros2 run`` / ``ros2 launch`` look), data
    files in ``share/``; intermediate files in ``build``. Returns the prefix's
    site-packages folder.
    """
    build.mkdir(parents=True, exist_ok=True)
    run_checked([sys.executable, "-W", "ignore", "setup.py", "--quiet",
                 "egg_info", "--egg-base", str(build),
                 "build", "--build-base", str(build / "build"),
                 "install", "--prefix", str(prefix), "--record", str(build / "install.log"),
                 "--install-scripts", str(prefix / "lib" / "brm_ros"), "--single-version-externally-managed"],
                cwd=project, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    # The layout of prefix/lib/... depends on the interpreter (site-packages,
    # dist-packages on Debian's): find where brm_ros went.
    found = sorted(prefix.glob("lib*/python*/*-packages/brm_ros/__init__.py"))
    assert len(found) == 1, f"brm_ros not installed once under {prefix}: {found}"
    return found[0].parent.parent


def copy_compiled_kernels(site_packages: Path, *, align_source_times: bool = False) -> int:
    """Copy the checkout's numba cache (``__pycache__/*.nbi``, ``*.nbc``) into an install of it; how many files.

    numba keeps a kernel's machine code next to its module, keyed by the
    module file's modification time and size and the function's code, not by
    the path; an install made from :func:`copy_project` keeps both (the copy and
    setuptools preserve times), so the installed modules load these instead of
    compiling (~15 CPU-seconds on the office planner's first roadmap). An entry
    that does not match (another numba, an edited file) is compiled as before;
    none at all (a fresh clone) neither. A wheel's install has new times:
    ``align_source_times`` gives an installed kernel module the checkout's time
    when its bytes are the checkout's (the same file; anything else keeps its
    own time and compiles). A cold compile is what every fresh clone's suite
    runs (the kernel warm-up, then every search test).
    """
    if align_source_times:
        for index in sorted((REPO / "brm_ros").rglob("__pycache__/*.nbi")):
            source = index.parent.parent / (index.name.split(".")[0] + ".py")
            installed = site_packages / source.relative_to(REPO)
            if source.is_file() and installed.is_file() and installed.read_bytes() == source.read_bytes():
                stat = source.stat()
                os.utime(installed, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    copied = 0
    for cached in sorted((REPO / "brm_ros").rglob("__pycache__/*.nb[ic]")):
        target = site_packages / cached.relative_to(REPO)
        if target.parent.parent.is_dir():          # the module's package is installed
            target.parent.mkdir(exist_ok=True)
            shutil.copy2(cached, target)
            copied += 1
    return copied


def environment_without_project(**extra: str) -> dict[str, str]:
    """This environment minus the variables that would point Python or ament at the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "AMENT_PREFIX_PATH")}
    env.update(extra)
    return env
