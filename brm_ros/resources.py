"""Where the package's ``config/`` folder (parameters files, maps, beacons) is.

The same files are found the way each kind of install expects, in this order:

1. **Source checkout or editable install** (``pip install -e``, ``colcon
   build --symlink-install``): the repository's top-level ``config/`` beside
   this package.
2. **colcon / ament install** (and any install registered in the ament index):
   ``<share of brm_ros>/config`` from
   ``ament_index_python.get_package_share_directory("brm_ros")``, when
   ``ament_index_python`` is importable, ``AMENT_PREFIX_PATH`` lists a prefix
   that holds the package and that folder holds the file asked for. This is
   the folder ROS users see and the launch files name
   (``$(ros2 pkg prefix brm_ros)/share/brm_ros/config``).
3. **Wheel or plain pip install**: the copy shipped inside the package as
   package data (``brm_ros/_config``, mapped from the top-level ``config/`` in
   ``setup.py``), read through :mod:`importlib.resources`.

No ROS module is imported at module level: the ROS-free tools use this too.
"""
from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Iterator, Optional

#: The ROS package name (ament index, ``share/`` folder).
PACKAGE_NAME = "brm_ros"
#: Folder of the package data inside the installed package (see ``setup.py``).
PACKAGE_DATA_FOLDER = "_config"
#: A file every copy of the config folder holds; marks a folder as the real one.
MARKER_FILE = "brm_planner.yaml"


def _source_tree_config() -> Optional[Path]:
    """The checkout's ``config/``, or None when this module is not in a source tree."""
    root = Path(__file__).resolve().parent.parent
    # package.xml beside config/ tells the checkout apart from a site-packages
    # folder that happens to hold an unrelated "config" directory.
    if (root / "package.xml").is_file() and (root / "config" / MARKER_FILE).is_file():
        return root / "config"
    return None


def _ament_share_config() -> Optional[Path]:
    """``<share>/brm_ros/config`` from the ament index, or None when there is none."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:  # no ROS on this machine: a pip install
        return None
    try:
        share = Path(get_package_share_directory(PACKAGE_NAME, print_warning=False))
    except (LookupError, OSError, ValueError):
        # LookupError: PackageNotFoundError (not in the index); OSError
        # (EnvironmentError): AMENT_PREFIX_PATH unset; ValueError: bad name.
        return None
    return share / "config"


def _package_data_config() -> Optional[Path]:
    """The ``config/`` copy shipped as package data, or None when absent."""
    try:
        folder = importlib.resources.files(PACKAGE_NAME) / PACKAGE_DATA_FOLDER
    except (ModuleNotFoundError, TypeError):
        return None
    # Only a folder on disk will do: a map YAML names its image by a path
    # relative to itself, which a zip archive cannot serve.
    if isinstance(folder, Path) and folder.is_dir():
        return folder
    return None


def _candidates() -> Iterator[Path]:
    """Every config folder that exists, in the order of the module docstring."""
    for lookup in (_source_tree_config, _ament_share_config, _package_data_config):
        folder = lookup()
        if folder is not None:
            yield folder


def config_directory() -> Path:
    """The ``config/`` folder of this install.

    Returns
    -------
    Path
        The first folder, in the order of the module docstring, that holds
        ``brm_planner.yaml``.

    Raises
    ------
    FileNotFoundError
        No copy of the config folder is installed (a broken install); the
        message lists the places looked at.
    """
    return _config_folder_holding(MARKER_FILE)


def config_file(relative: str | Path) -> Path:
    """A file of the ``config/`` folder, e.g. ``config_file("maps/office.yaml")``.

    Parameters
    ----------
    relative : str or Path
        Path relative to the config folder.

    Returns
    -------
    Path
        The file in the first config folder (source tree, ament share, package
        data) that holds it. When none holds it, the path it would have in
        :func:`config_directory`, so that the caller's own error message
        names a sensible place.

    Raises
    ------
    ValueError
        ``relative`` is absolute.
    FileNotFoundError
        No config folder is installed at all.
    """
    relative = Path(relative)
    if relative.is_absolute():
        raise ValueError(f"config_file: expected a path relative to the config folder, got {relative}")
    try:
        return _config_folder_holding(relative) / relative
    except FileNotFoundError:
        return config_directory() / relative


def _config_folder_holding(relative: str | Path) -> Path:
    looked_at = []
    for folder in _candidates():
        if (folder / relative).is_file():
            return folder
        looked_at.append(str(folder))
    places = ", ".join(looked_at) or "no source tree, no ament share, no package data"
    raise FileNotFoundError(f"{PACKAGE_NAME}: no config folder holding {relative} ({places})")


__all__ = ["MARKER_FILE", "PACKAGE_DATA_FOLDER", "PACKAGE_NAME", "config_directory", "config_file"]
