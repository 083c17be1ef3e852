"""Message definitions, type hashes and QoS profiles, as rosbag2 writes them.

- :func:`schema_text`: the ``ros2msg`` schema of a type: the root .msg, then every nested
  dependency once (``=====...`` separator, ``MSG: pkg/Type``);
- :func:`type_hash`: the RIHS01 type hash from ``share/<pkg>/msg/<Type>.json``;
- :func:`qos_yaml`: ``offered_qos_profiles`` as a YAML string (Jazzy policy names);
- :func:`share_dirs`: where the message definitions are looked up.

This needs the ROS message packages only for their files under ``share/``; it imports none.
"""
from __future__ import annotations

import json
import os
import re
import sys
import sysconfig
from pathlib import Path

import yaml

from ...errors import BagError

__all__ = ['schema_text', 'type_hash', 'qos_yaml', 'share_dirs']

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def share_dirs() -> list[Path]:
    """Where message definitions are looked up.

    Returns
    -------
    list of Path
        ``<prefix>/share`` of every ``AMENT_PREFIX_PATH`` entry, then of this Python's data
        and ``sys.prefix`` directories.
    """
    dirs = []
    for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if p:
            dirs.append(Path(p) / 'share')
    dirs += [Path(sysconfig.get_paths()['data']) / 'share', Path(sys.prefix) / 'share']
    return dirs


def _msg_file(pkg: str, name: str, ext: str) -> Path:
    for d in share_dirs():
        p = d / pkg / 'msg' / f'{name}.{ext}'
        if p.is_file():
            return p
    raise FileNotFoundError(f'message definition {pkg}/msg/{name}.{ext} not found under '
                            f'{", ".join(str(d) for d in share_dirs())}')


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'message type {type_name!r}: expected pkg/msg/Type')


def schema_text(type_name: str) -> str:
    """ros2msg schema: root definition, then each nested type once, depth first.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).

    Returns
    -------
    str
        The schema text rosbag2 writes (``=====...`` separator, ``MSG: pkg/Type``).
    """
    pkg, name = _split(type_name)
    root = _msg_file(pkg, name, 'msg').read_text()
    out, seen = [root], set()

    def deps(text, ctx_pkg):
        found = []
        for line in text.splitlines():
            tokens = line.split('#', 1)[0].split()
            if len(tokens) < 2 or '=' in tokens[1]:
                continue                      # blank, comment or constant
            base = re.sub(r'<=\d+$', '', re.sub(r'\[.*\]$', '', tokens[0]))
            if base in PRIMITIVES:
                continue
            if '/' in base:
                p, n = base.split('/')[0], base.split('/')[-1]
            elif base == 'Header':
                p, n = 'std_msgs', 'Header'
            else:
                p, n = ctx_pkg, base
            found.append((p, n))
        return found

    def visit(text, ctx):
        for p, n in deps(text, ctx):
            if (p, n) in seen:
                continue
            seen.add((p, n))
            t = _msg_file(p, n, 'msg').read_text()
            out.append('\n' + '=' * 80 + '\n' + f'MSG: {p}/{n}\n' + t)
            visit(t, p)

    visit(root, pkg)
    return ''.join(out)


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` (``pkg/msg/Type``) from its installed .json.

    Parameters
    ----------
    type_name : str

    Returns
    -------
    str
        ``RIHS01_<hex>``.
    """
    pkg, name = _split(type_name)
    data = json.loads(_msg_file(pkg, name, 'json').read_text())
    full = f'{pkg}/msg/{name}'
    for h in data.get('type_hashes', []):
        if h.get('type_name') == full:
            return h['hash_string']
    raise KeyError(f'no type hash for {full}')


def qos_yaml(reliable: bool, depth: int = 10, transient_local: bool = False) -> str:
    """offered_qos_profiles as rosbag2 Jazzy writes it in MCAP channel metadata: a YAML list as a
    string (``serialize_rclcpp_qos_vector``, version 9 forms: policy names, ``{sec, nsec}``
    durations, RMW_DURATION_INFINITE = 9223372036 s 854775807 ns). metadata.yaml (version 9)
    holds the same list as a YAML sequence, not a string.

    Parameters
    ----------
    reliable : bool
        Reliability ``reliable`` (else ``best_effort``).
    depth : int
        History depth (keep_last).
    transient_local : bool
        Durability ``transient_local`` (else ``volatile``).

    Returns
    -------
    str
        The YAML text (no trailing newline).
    """
    inf = {'sec': 9223372036, 'nsec': 854775807}
    prof = {'history': 'keep_last', 'depth': depth,
            'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient_local else 'volatile',
            'deadline': dict(inf), 'lifespan': dict(inf), 'liveliness': 'automatic',
            'liveliness_lease_duration': dict(inf), 'avoid_ros_namespace_conventions': False}
    return yaml.safe_dump([prof], sort_keys=False).rstrip('\n')
