"""Settings files: the node's ``ros__parameters`` YAML and the plain ``zones:``/``prediction:``
YAML.

Both hold the names of :mod:`gear_modal_ros.monitor.settings`; a bad file gives a
:class:`~gear_modal_ros.errors.SettingsError` that names the file and the setting.

A ``ros__parameters`` file is read as rcl and rclpy read it: its node sections are the paths of
keys down to a ``ros__parameters`` mapping (``/t1/gear_modal_monitor:``, or ``t1:`` holding
``gear_modal_monitor:``), a section applies to a node when its key, with a leading ``/``, matches
the node's full name with ``/*`` standing for one name and ``/**`` for any number of them, and the
sections that apply are merged in file order. ``/**:`` applies to every node in every namespace.
"""
from __future__ import annotations

import re
from pathlib import Path

from ..errors import SettingsError
from ..model.yaml_limits import load_yaml
from ..monitor.settings import GROUP_OF, ROS_OWN_PARAMETERS, MonitorSettings

__all__ = ['load_params_file', 'load_settings', 'node_sections', 'section_applies',
           'params_files_in']

PARAMS_KEY = 'ros__parameters'


def _read_yaml(path, aliases: bool = True) -> tuple[Path, object]:
    # size, depth and alias limits; a message never quotes the file
    p = Path(path)
    limits = {} if aliases else {'max_aliases': 0}       # rcl refuses every alias
    try:
        return p, load_yaml(p, str(p), error=SettingsError, mapping=False, **limits) or {}
    except SettingsError as exc:
        if aliases or 'more than 0 aliases' not in str(exc):
            raise
        where = str(exc).rsplit('(', 1)[-1].rstrip(')')
        raise SettingsError(f'{p}: a YAML alias ({where}): a ROS 2 parameter file may not use '
                            'aliases (rcl refuses them)') from None


def _settings(p: Path, values: dict) -> MonitorSettings:
    values = {k: v for k, v in values.items() if k not in ROS_OWN_PARAMETERS}
    try:
        return MonitorSettings.from_flat(values)
    except SettingsError as exc:
        raise SettingsError(f'{p}: {exc}') from None


def node_sections(path) -> list[tuple[str, dict]]:
    """The node sections of a ``ros__parameters`` file, checked as rcl would read them.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    list of (str, dict)
        (node key such as ``/**`` or ``t1/gear_modal_monitor``, its parameters), in file order.

    Raises
    ------
    SettingsError
        One line naming the file: missing, unreadable, not YAML, an alias (rcl refuses them),
        not a mapping of node names to ``ros__parameters``, or without any such section.
    """
    p, data = _read_yaml(path, aliases=False)
    if not isinstance(data, dict) or not data:
        raise SettingsError(f'{p}: not a ROS 2 parameter file (expected '
                            f'"<node>: {PARAMS_KEY}: <name>: <value>" mappings)')
    found: list[tuple[str, dict]] = []
    _collect(p, data, '', found)
    if not found:
        raise SettingsError(f'{p}: no "{PARAMS_KEY}:" section under a node name')
    return found


def _collect(p: Path, data: dict, prefix: str, found: list):
    """Walk the node-name levels of ``data`` down to their ``ros__parameters``."""
    for key, value in data.items():
        if key == PARAMS_KEY:
            if not prefix:
                raise SettingsError(f'{p}: "{PARAMS_KEY}:" needs a node name above it '
                                    '(e.g. "/**:")')
            if not isinstance(value, dict):
                raise SettingsError(f'{p}: {prefix}: {PARAMS_KEY} must be a mapping of '
                                    'parameter names to values')
            found.append((prefix, value))
            continue
        name = f'{prefix}/{str(key).strip("/")}' if prefix else str(key)
        if not isinstance(value, dict):
            raise SettingsError(f'{p}: {name[:80]}: expected a node name or namespace holding '
                                f'"{PARAMS_KEY}:"')
        _collect(p, value, name, found)


def section_applies(key: str, node_fqn: str) -> bool:
    """Whether a parameter file's node key applies to the node ``node_fqn`` (rclpy's rule).

    Parameters
    ----------
    key : str
        The section's key: ``gear_modal_monitor``, ``/t1/gear_modal_monitor``, ``/**``,
        ``/*/gear_modal_monitor``, ...
    node_fqn : str
        The node's fully qualified name, e.g. ``/t1/gear_modal_monitor``.

    Returns
    -------
    bool
        True if the key, with a leading ``/``, matches the whole name; ``/*`` is one name,
        ``/**`` any number of names (rclpy's ``_populate_node_parameters_from_rcl_params``).
    """
    name = key if key.startswith('/') else '/' + key
    regex = ''.join(r'(/\w+)*' if tok == '/**' else r'(/\w+)' if tok == '/*' else re.escape(tok)
                    for tok in re.split(r'(/\*\*|/\*)', name) if tok)
    return re.fullmatch(regex, node_fqn) is not None


def params_files_in(argv) -> list[str]:
    """The ``--params-file`` paths of the ``--ros-args`` sections of a command line.

    Parameters
    ----------
    argv : sequence of str

    Returns
    -------
    list of str
        In the order given.

    Raises
    ------
    SettingsError
        A ``--params-file`` without a path.
    """
    files, ros, it = [], False, iter(argv)
    for arg in it:
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg == '--params-file':
            path = next(it, None)
            if path is None or path in ('--', '--ros-args'):
                raise SettingsError('--params-file needs a file path')
            files.append(path)
    return files


def load_params_file(path, node_name: str = 'gear_modal_monitor',
                     namespace: str = '/') -> MonitorSettings:
    """Settings from a ``ros__parameters`` YAML: the sections that apply to the node, merged.

    Parameters
    ----------
    path : path-like
    node_name : str
    namespace : str
        The node's namespace (``/`` or e.g. ``/t1``): the sections read are those the node
        ``namespace/node_name`` would get (``/**``, its full name, ``node_name`` in ``/``...).

    Returns
    -------
    MonitorSettings
        Defaults for every parameter the file does not set.
    """
    fqn = f'{namespace.rstrip("/")}/{node_name}'
    sections = [values for key, values in node_sections(path) if section_applies(key, fqn)]
    if not sections:
        raise SettingsError(f'{Path(path)}: no section applies to {fqn} (expected "/**:" or '
                            f'"{node_name}:" with {PARAMS_KEY})')
    merged: dict = {}
    for values in sections:
        merged.update(values)
    return _settings(Path(path), merged)


def load_settings(path) -> MonitorSettings:
    """Settings from a plain YAML with ``zones:`` and ``prediction:`` sections
    (``config/prediction.yaml``); each key must be a setting of its section's group.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    MonitorSettings
        Defaults for what the file does not set.
    """
    p, data = _read_yaml(path)
    if not isinstance(data, dict):
        raise SettingsError(f'{p}: expected a mapping with zones: and prediction:')
    unknown = set(data) - {'zones', 'prediction'}
    if unknown:
        raise SettingsError(f'{p}: unknown section(s) {sorted(unknown)}; expected zones, '
                            'prediction')
    flat = {}
    for section in ('zones', 'prediction'):
        sec = data.get(section) or {}
        if not isinstance(sec, dict):
            raise SettingsError(f'{p}: {section}: expected a mapping')
        for key, value in sec.items():
            if GROUP_OF.get(key) != section:
                known = sorted(n for n, g in GROUP_OF.items() if g == section)
                raise SettingsError(f'{p}: {section}.{key}: unknown key; known: '
                                    f'{", ".join(known)}')
            flat[key] = value
    return _settings(p, flat)
