"""Packaged resources: the models and configs installed with the package (``share/gear_modal_ros``).

Found from any working directory: through the ament index when it knows the package (a
sourced ROS 2 workspace), else beside the installed package (``<prefix>/lib/pythonX.Y/
site-packages/gear_modal_ros`` -> ``<prefix>/share/gear_modal_ros``; pip, colcon), else in the
interpreter's prefix, else in the source tree (an editable install).
"""
from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

__all__ = ['PACKAGE', 'PAPER_CASE', 'share_dir', 'config_path', 'default_model_path',
           'resolve_model_path']

PACKAGE = 'gear_modal_ros'
PAPER_CASE = 'paper_case.yaml'


def _candidates() -> list[Path]:
    """Directories that may hold ``config/``, most specific first."""
    out = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            out.append(Path(get_package_share_directory(PACKAGE)))
        except (PackageNotFoundError, ValueError, LookupError, OSError):
            pass
    except ImportError:
        pass
    here = Path(__file__).resolve()                 # <pkg>/io/resources.py
    site = here.parents[2]                          # site-packages (or the source tree)
    if site.name in ('site-packages', 'dist-packages'):
        out.append(site.parents[2] / 'share' / PACKAGE)     # <prefix>/lib/pythonX.Y/...
    out += [Path(sysconfig.get_paths()['data']) / 'share' / PACKAGE,
            Path(sys.prefix) / 'share' / PACKAGE,
            here.parents[2]]                        # the source tree: <repo>/config
    return out


def share_dir() -> Path | None:
    """The first candidate directory that holds ``config/paper_case.yaml`` (None if none)."""
    for d in _candidates():
        if (d / 'config' / PAPER_CASE).is_file():
            return d
    return None


def config_path(name: str) -> Path:
    """A packaged config file such as ``monitor.yaml``.

    Parameters
    ----------
    name : str
        File name under ``config/``.

    Returns
    -------
    Path
        Its installed path; if no installation is found, ``<package share>/config/name`` is
        returned anyway so the caller's "not found" names the expected place.
    """
    d = share_dir()
    if d is None:
        return _candidates()[0] / 'config' / name
    return d / 'config' / name


def default_model_path() -> Path:
    """The embedded paper case, ``config/paper_case.yaml`` of the installed package.

    Returns
    -------
    Path
    """
    return config_path(PAPER_CASE)


def resolve_model_path(path: str | Path | None) -> Path:
    """``path`` as a Path, or the embedded paper case when it is empty or None; a bare file
    name that is not in the working directory is looked up among the shipped models
    (``grc750_drivetrain.yaml``), so a parameter file works from any directory."""
    if not path:
        return default_model_path()
    p = Path(path)
    if not p.exists() and p.parent == Path('.') and config_path(p.name).is_file():
        return config_path(p.name)
    return p
