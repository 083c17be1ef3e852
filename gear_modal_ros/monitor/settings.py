"""Monitor settings: one definition for the ROS parameters, the YAML files and the dataclasses.

Every setting is a field of one of the group dataclasses below, declared with :func:`setting`
(default, description, range, whether a change rebuilds the zone map). From these fields come

- the node's ROS parameters (:data:`PARAMETERS`: names, descriptions, ranges),
- the ``ros__parameters`` file of ``gear-modal replay --params`` and the plain ``zones:`` /
  ``prediction:`` file of ``gear-modal zones --settings`` (:mod:`gear_modal_ros.io.params`),
- the dataclasses the monitor runs on (:class:`ZoneSettings`, :class:`PredictionSettings`, ...).

A name means the same thing everywhere. A single value is checked by :meth:`Setting.check`
(type, range, choices); each rule that ties fields together is checked once, in the
``__post_init__`` of the group that owns both fields, or in :class:`MonitorSettings` when the
fields belong to different groups. Every failure is a :class:`~gear_modal_ros.errors.SettingsError`
naming the setting.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..errors import SettingsError
from ..units import SPEED_UNITS
from .sources import SPEED_TYPES, TORQUE_TYPES, SpeedSource, topic_name_problem
from .trend import TREND_PAIRS

__all__ = ['ROS_OWN_PARAMETERS', 'Setting', 'setting', 'ZoneSettings', 'PredictionSettings', 'InputSettings',
           'SessionSettings', 'OutputSettings', 'MonitorSettings', 'PARAMETERS', 'BY_NAME']


#: parameters every rclpy node has (not settings of the monitor): a params file may set them for
#: the node; the replay and the settings ignore them
ROS_OWN_PARAMETERS = ('use_sim_time',)


@dataclass(frozen=True)
class Setting:
    """One setting: its name, default, description, range and choices.

    Parameters
    ----------
    name : str
        The field name, the ROS parameter name and the YAML key.
    default : bool, int, float, str or list
        The default; its type is the setting's type.
    description : str
        What it does, with its unit.
    lo, hi : float or None
        Inclusive bounds of a number.
    choices : tuple of str or None
        The valid strings.
    rebuild : bool
        A change needs a new zone map (or model), built in the background.
    fixed : bool
        Set at start-up only (a read-only ROS parameter): topics, outputs.
    """

    name: str
    default: object
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    rebuild: bool = False
    fixed: bool = False

    @property
    def kind(self) -> type:
        """bool, int, float, str or list: the type of the default."""
        return type(self.default)

    def check(self, value) -> str | None:
        """None if ``value`` is valid for this setting, else the reason (naming it)."""
        d, name = self.default, self.name
        if isinstance(d, bool):
            return None if isinstance(value, bool) else f'{name} must be a boolean (true/false)'
        if isinstance(d, (int, float)):
            return self._check_number(value)
        if isinstance(d, list):
            return None if isinstance(value, (list, tuple)) else f'{name} must be a list'
        if not isinstance(value, str):
            return f'{name} must be a string'
        if self.choices and value not in self.choices:
            return f'{name} = {value!r}: expected one of {", ".join(self.choices)}'
        return None

    def _check_number(self, value) -> str | None:
        name = self.name
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name} must be a number'
        if isinstance(self.default, int) and not isinstance(value, int):
            return f'{name} must be an integer'
        if not math.isfinite(value):
            return f'{name} = {value}: must be finite'
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            return f'{name} = {value}: must lie in [{self.lo:g}, {self.hi:g}]'
        return None


def setting(default, description: str, lo=None, hi=None, *, choices=None, rebuild=False,
            fixed=False):
    """A dataclass field that is a setting (see :class:`Setting`); its name is the field's."""
    meta = {'setting': dict(default=default, description=description, lo=lo, hi=hi,
                            choices=None if choices is None else tuple(choices),
                            rebuild=rebuild, fixed=fixed)}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def settings_of(cls) -> list[Setting]:
    """The :class:`Setting` of every field of a settings dataclass, in declaration order."""
    return [Setting(f.name, **f.metadata['setting']) for f in fields(cls)
            if 'setting' in f.metadata]


def documented(cls):
    """Append a numpydoc ``Parameters`` section made from the settings' own descriptions."""
    lines = ['', 'Parameters', '----------']
    for s in settings_of(cls):
        rng = '' if s.lo is None else f', in [{s.lo:g}, {s.hi:g}]'
        more = (' (rebuilds the zone map)' if s.rebuild else
                ' (start-up only)' if s.fixed else '')
        lines += [f'{s.name} : {s.kind.__name__}, default {s.default!r}{rng}',
                  f'    {s.description}{more}.']
    cls.__doc__ = (cls.__doc__ or '').rstrip() + '\n' + '\n'.join(lines) + '\n'
    return cls


class _Group:
    """Shared behaviour of the settings groups: every field checked on construction."""

    def __post_init__(self):
        for s in settings_of(type(self)):
            value = getattr(self, s.name)
            if isinstance(value, int) and not isinstance(value, bool) and s.kind is float:
                object.__setattr__(self, s.name, float(value))      # YAML 2 -> 2.0
                value = float(value)
            if isinstance(value, tuple) and s.kind is list:
                object.__setattr__(self, s.name, list(value))
            why = s.check(value)
            if why:
                raise SettingsError(why)
        self._check_fields()

    def _check_fields(self):
        """Rules between fields of this group (none by default)."""


@documented
@dataclass(frozen=True)
class ZoneSettings(_Group):
    """What the zone map is built from (all of it is part of the zone-cache key)."""

    harmonics: int = setting(10, 'number of harmonics n of the Hill problem', 1, 40,
                             rebuild=True)
    zone_min_rad_s: float = setting(0.0, 'zone-map range min [rad/s]; 0: the model\'s '
                                    'operating range', 0.0, 1e6, rebuild=True)
    zone_max_rad_s: float = setting(0.0, 'zone-map range max [rad/s]; 0: the model\'s '
                                    'operating range', 0.0, 1e6, rebuild=True)
    zone_step_rad_s: float = setting(2.0, 'zone-map sweep step [rad/s]', 0.01, 100.0,
                                     rebuild=True)
    zone_k_max: int = setting(3, 'parametric harmonics 1..k_max in the zone map', 1, 20,
                              rebuild=True)
    nf_warn: float = setting(1.0, 'parametric zone: NF_(j,k) below this (Eq. 23)', 1e-6, 100.0,
                             rebuild=True)
    zone_k_forced: int = setting(3, 'forced mesh orders 1..k_forced in the zone map', 0, 20,
                                 rebuild=True)
    zone_forced_band: float = setting(0.02, 'forced coincidence: |k Omega - w| <= band * w',
                                      1e-4, 0.49, rebuild=True)
    cross_stage_pairs: list = setting([''], 'drivetrain stage pairs "a:b" with a two-frequency '
                                      '(lattice) analysis: its basis and NF updated beside the '
                                      'per-stage ones, its cross-stage zones in the map; [""]: '
                                      'none', rebuild=True)
    lattice_harmonics: int = setting(3, 'lattice extent |k1|, |k2| <= this of the two-frequency '
                                     'analysis', 1, 10, rebuild=True)

    MAX_POINTS = 200_000          # sweep points of one zone map (about an hour at n = 10)

    def pairs(self) -> list:
        """The cross-stage pairs given (empty entries are none)."""
        return [str(p) for p in self.cross_stage_pairs if str(p)]

    def _check_fields(self):
        self._check_points(self.zone_min_rad_s, self.zone_max_rad_s)
        for p in self.pairs():
            a, sep, b = str(p).partition(':')
            if not sep or not a or not b or a == b:
                raise SettingsError(f'cross_stage_pairs: {p!r} is not "stage_a:stage_b" '
                                    '(two different stages)')
        if self.zone_k_max > self.harmonics:
            raise SettingsError(f'zone_k_max = {self.zone_k_max}: must not exceed harmonics '
                                f'({self.harmonics})')
        lo, hi = self.zone_min_rad_s, self.zone_max_rad_s
        if lo and hi and not lo < hi:
            raise SettingsError(f'zone range [{lo:g}, {hi:g}] rad/s: zone_min_rad_s must be '
                                'below zone_max_rad_s')

    def _check_points(self, lo: float, hi: float):
        if lo and hi and (hi - lo) / self.zone_step_rad_s > self.MAX_POINTS:
            raise SettingsError(f'zone range {lo:g}..{hi:g} rad/s in steps of '
                                f'{self.zone_step_rad_s:g}: more than {self.MAX_POINTS} sweep '
                                'points; narrow the range or take a larger zone_step_rad_s')

    def resolved(self, operating_range_rad_s) -> 'ZoneSettings':
        """These settings with a zero range end replaced by the model's operating range."""
        lo, hi = self.zone_min_rad_s, self.zone_max_rad_s
        if lo and hi:
            return self
        if operating_range_rad_s is None:
            raise SettingsError('no mesh-frequency range: set zone_min_rad_s and '
                                'zone_max_rad_s or the model\'s operating_range_rad_s')
        lo, hi = lo or float(operating_range_rad_s[0]), hi or float(operating_range_rad_s[1])
        self._check_points(lo, hi)
        if not 0 < lo < hi:
            raise SettingsError(f'zone range [{lo:g}, {hi:g}] rad/s (with the model\'s '
                                'operating range): zone_min_rad_s must be below '
                                'zone_max_rad_s')
        return replace(self, zone_min_rad_s=lo, zone_max_rad_s=hi)


@documented
@dataclass(frozen=True)
class PredictionSettings(_Group):
    """Warning thresholds, hysteresis, speed trend and sample validation."""

    nf_error: float = setting(0.3, 'ERROR inside a parametric zone below this NF', 1e-6,
                              100.0)
    margin_warn: float = setting(0.5, 'WARN inside a principal parametric region whose '
                                 'stability margin (1 - damping scale at onset) is below this',
                                 0.0, 1.0)
    nf_hysteresis: float = setting(1.25, 'leave an NF ERROR only above nf_error times this',
                                   1.0, 10.0)
    horizon_s: float = setting(30.0, 'WARN when a zone is predicted within this time [s]', 0.1,
                               3600.0)
    stale_s: float = setting(2.0, 'STALE without valid speed for this long [s]', 0.05, 3600.0)
    clear_s: float = setting(2.0, 'a lower level only after it held this long [s]', 0.0, 600.0)
    alarm_deadband_rad_s: float = setting(2.0, 'WARN band around zones [rad/s]', 0.0, 1000.0)
    alarm_deadband_frac: float = setting(0.01, 'WARN band around zones as a fraction of Omega',
                                         0.0, 0.5)
    window_s: float = setting(5.0, 'speed-trend window [s]', 0.1, 600.0)
    trend_pairs: str = setting('all', 'speed-trend estimator: all (Theil-Sen, every pair) or '
                               'disjoint (Theil\'s abbreviated method: pairs i, i + m/2); '
                               'both incremental', choices=TREND_PAIRS)
    monitored_min_rad_s: float = setting(0.0, 'monitored range of Omega, min [rad/s]; warnings '
                                         'outside are informational; 0: the zone-map range',
                                         0.0, 1e6)
    monitored_max_rad_s: float = setting(0.0, 'monitored range, max [rad/s]; 0: the zone-map '
                                         'range', 0.0, 1e6)
    max_mesh_frequency_rad_s: float = setting(1e5, 'samples above this mesh frequency are '
                                              'rejected [rad/s]', 1.0, 1e7)
    max_accel_rad_s2: float = setting(1e4, 'samples implying a faster change of the mesh '
                                      'frequency are rejected [rad/s^2]', 1e-3, 1e9)
    allow_reversal: bool = setting(False, 'negative speeds are valid')

    def _check_fields(self):
        lo, hi = self.monitored_min_rad_s, self.monitored_max_rad_s
        if lo and hi and not lo < hi:
            raise SettingsError(f'monitored range [{lo:g}, {hi:g}] rad/s: monitored_min_rad_s '
                                'must be below monitored_max_rad_s')

    def monitored_range(self, zone_range_rad_s) -> tuple[float, float]:
        """(min, max) monitored Omega in rad/s, a zero end taken from the zone-map range."""
        return (self.monitored_min_rad_s or float(zone_range_rad_s[0]),
                self.monitored_max_rad_s or float(zone_range_rad_s[1]))


@documented
@dataclass(frozen=True)
class InputSettings(_Group):
    """The speed sources (the first is the primary) and the optional torque input."""

    speed_topics: list = setting(['/rotor_speed'], 'speed topics; the first is the primary',
                                 fixed=True)
    speed_types: list = setting(['std_msgs/msg/Float64'], 'message type per topic: '
                                + ', '.join(SPEED_TYPES), fixed=True)
    speed_units: list = setting(['rpm'], 'unit per topic: ' + ', '.join(SPEED_UNITS))
    speed_ratios: list = setting([1.0], 'wheel-shaft speed per measured speed, per topic')
    speed_joint_names: list = setting([''], 'joint name per topic (sensor_msgs/JointState only)')
    disagreement_tolerance: float = setting(0.02, 'relative speed difference between sources '
                                            'that raises a WARN', 0.0, 1.0)
    torque_topic: str = setting('', 'optional torque topic (std_msgs Float64/Float32, N m): the '
                                'mesh stiffness follows the load; empty: the model\'s design '
                                'torque', fixed=True)
    torque_type: str = setting('std_msgs/msg/Float64', 'message type of torque_topic',
                               choices=TORQUE_TYPES, fixed=True)
    torque_ratio: float = setting(1.0, 'pinion torque of the first load-dependent mesh per '
                                  'measured torque', -1e6, 1e6)

    def _check_fields(self):
        self.sources()
        topics = list(self.speed_topics) + ([self.torque_topic] if self.torque_topic else [])
        if self.torque_topic and topic_name_problem(self.torque_topic):
            raise SettingsError(f'torque_topic {self.torque_topic!r}: not a valid ROS topic name '
                                f'({topic_name_problem(self.torque_topic)})')
        twice = sorted({t for t in topics if topics.count(t) > 1})
        if twice:
            raise SettingsError(f'speed_topics / torque_topic: {", ".join(twice)} listed more '
                                'than once (each topic is one input)')

    def sources(self) -> list[SpeedSource]:
        """The speed sources; a one-entry list applies to every topic."""
        topics = list(self.speed_topics)
        if not topics:
            raise SettingsError('speed_topics: at least one speed topic is needed')
        columns = [self._per_topic(name, len(topics)) for name in
                   ('speed_types', 'speed_units', 'speed_ratios', 'speed_joint_names')]
        return [SpeedSource(t, ty, u, r, j) for t, ty, u, r, j in zip(topics, *columns)]

    def _per_topic(self, name: str, n: int) -> list:
        values = list(getattr(self, name))
        if not values:
            values = [BY_NAME[name].default[0]]
        if len(values) == 1:
            values = values * n
        if len(values) != n:
            raise SettingsError(f'{name}: {len(values)} entries for {n} speed_topics')
        return values


@documented
@dataclass(frozen=True)
class SessionSettings(_Group):
    """The model, and how often the monitoring session evaluates and updates the basis."""

    model_file: str = setting('', 'model YAML; empty: the embedded paper case', rebuild=True)
    model_dirs: list = setting([''], 'directories a model_file set at run time must lie in; [""]: '
                               'any (start-up values are not restricted)', fixed=True)
    autostart: bool = setting(True, 'configure and activate at start-up (a plain node); false: '
                              'a managed node that waits for configure and activate', fixed=True)
    zone_cache_dir: str = setting('', 'zone-map cache; empty: $XDG_CACHE_HOME/gear_modal_ros',
                                  fixed=True)
    evaluate_period_s: float = setting(0.01, 'evaluate the states at most this often in sample '
                                       'time [s] (every sample at or below the input rate)',
                                       0.0, 10.0)
    basis_period_s: float = setting(0.1, 'recompute the basis at most this often in sample '
                                    'time [s]', 0.0, 60.0)
    omega_deadband_rad_s: float = setting(1.0, 'recompute the basis when Omega moved more '
                                          '[rad/s]', 0.0, 1000.0)
    torque_rebuild_fraction: float = setting(0.1, 'rebuild the stiffness and the zone map when '
                                             'the torque moved by more than this fraction of '
                                             'the model\'s torque', 0.001, 10.0)



@documented
@dataclass(frozen=True)
class OutputSettings(_Group):
    """Where and how the node logs (MCAP bag, Rerun recording) and what it publishes."""

    output_dir: str = setting('out/monitor', 'directory for the MCAP bag and the .rrd', fixed=True)
    mcap_enabled: bool = setting(True, 'log every input and output message to a rosbag2 MCAP '
                                 'bag', fixed=True)
    mcap_max_bytes: int = setting(256 * 1024 * 1024, 'rotate MCAP files at this size [bytes]',
                                  65536, 2 ** 40, fixed=True)
    mcap_chunk_bytes: int = setting(32768, 'MCAP chunk size [bytes]: after a crash every '
                                    'message older than the last completed chunk is '
                                    'recoverable', 1024, 64 * 1024 * 1024, fixed=True)
    rerun_enabled: bool = setting(True, 'log to an .rrd file beside the bag', fixed=True)
    rerun_rotate_s: float = setting(3600.0, 'start a new .rrd part after this much log time '
                                    '[s]; 0: never', 0.0, 1e7, fixed=True)
    rerun_connect: str = setting('', 'also stream to a Rerun viewer at this gRPC URL '
                                 '(e.g. rerun+http://127.0.0.1:9876/proxy)', fixed=True)
    hardware_id: str = setting('gear-stage', 'hardware_id of the diagnostics', fixed=True)
    diagnostics_period_s: float = setting(1.0, 'publish /diagnostics at least this often [s]',
                                          0.01, 3600.0, fixed=True)


GROUPS = {'zones': ZoneSettings, 'prediction': PredictionSettings, 'inputs': InputSettings,
          'session': SessionSettings, 'outputs': OutputSettings}
PARAMETERS: list[Setting] = [s for cls in GROUPS.values() for s in settings_of(cls)]
BY_NAME: dict[str, Setting] = {s.name: s for s in PARAMETERS}
GROUP_OF: dict[str, str] = {s.name: g for g, cls in GROUPS.items() for s in settings_of(cls)}
assert len(BY_NAME) == len(PARAMETERS), 'a setting name is defined twice'


@dataclass(frozen=True)
class MonitorSettings:
    """All settings of a monitor, by group; build it from flat names with :meth:`from_flat`.

    Parameters
    ----------
    zones : ZoneSettings
        What the zone map is built from.
    prediction : PredictionSettings
        Thresholds, hysteresis, trend and sample validation.
    inputs : InputSettings
        Speed sources and the torque input.
    session : SessionSettings
        The model file and the session's update rates.
    outputs : OutputSettings
        Bag, recording and diagnostics.

    Notes
    -----
    Settings are read flat too (``settings.nf_warn``), as ROS parameters are.
    """

    zones: ZoneSettings = field(default_factory=ZoneSettings)
    prediction: PredictionSettings = field(default_factory=PredictionSettings)
    inputs: InputSettings = field(default_factory=InputSettings)
    session: SessionSettings = field(default_factory=SessionSettings)
    outputs: OutputSettings = field(default_factory=OutputSettings)

    def __post_init__(self):
        # the one rule across groups: the ERROR threshold lies below the zone threshold
        if self.prediction.nf_error >= self.zones.nf_warn:
            raise SettingsError(f'nf_error = {self.prediction.nf_error:g} must be below '
                                f'nf_warn = {self.zones.nf_warn:g}')

    @classmethod
    def from_flat(cls, values: dict, base: 'MonitorSettings | None' = None) -> 'MonitorSettings':
        """Settings from ``{name: value}`` (ROS parameter names), the rest from ``base``.

        Raises
        ------
        SettingsError
            An unknown name, a bad value or a broken cross-field rule; the message names it.
        """
        base = base or cls()
        by_group: dict[str, dict] = {g: {} for g in GROUPS}
        for name, value in values.items():
            s = BY_NAME.get(name)
            if s is None:
                raise SettingsError(f'unknown setting {name!r}')
            why = s.check(value)
            if why:
                raise SettingsError(why)
            by_group[GROUP_OF[name]][name] = value
        groups = {g: replace(getattr(base, g), **v) if v else getattr(base, g)
                  for g, v in by_group.items()}
        return cls(**groups)

    def replace(self, **values) -> 'MonitorSettings':
        """A copy with some settings changed (flat names), validated."""
        return MonitorSettings.from_flat(values, self)

    def to_flat(self) -> dict:
        """``{name: value}`` of every setting (the ROS parameters)."""
        return {s.name: getattr(getattr(self, GROUP_OF[s.name]), s.name) for s in PARAMETERS}

    def __getattr__(self, name):
        # flat read access, as for ROS parameters: settings.nf_warn, settings.output_dir
        group = GROUP_OF.get(name)
        if group is None:
            raise AttributeError(name)
        return getattr(object.__getattribute__(self, group), name)

    def changed(self, other: 'MonitorSettings') -> set[str]:
        """Names of the settings whose values differ from ``other``."""
        a, b = self.to_flat(), other.to_flat()
        return {k for k in a if a[k] != b[k]}

    def sources(self) -> list[SpeedSource]:
        """The configured speed sources, primary first."""
        return self.inputs.sources()

