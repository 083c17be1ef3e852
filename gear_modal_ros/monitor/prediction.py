"""Resonance prediction: margins, time to entry and graded states per mode, with hysteresis.

From the mesh frequency alone (and the zone map of the model) the predictor tells which zone is
near, how near (signed margin), how soon (time to entry from the speed trend) and how bad:

- OK;
- WARN: inside a parametric zone with nf_error <= NF < nf_warn, inside a forced coincidence,
  inside a principal parametric region whose stability margin is below ``margin_warn``, or
  predicted to enter any of these within ``horizon_s``;
- ERROR: inside an instability zone (a Floquet multiplier |mu| > 1), inside a principal region
  unstable at the nominal damping (margin <= 0) or inside a parametric zone with NF < nf_error;
- STALE: no valid speed sample for ``stale_s``.

Hysteresis, so a speed hovering at a zone edge does not flap: WARN is set within one deadband of
a zone (deadband = max(deadband_rad_s, deadband_frac * Omega)) and cleared only two deadbands
out, an NF-ERROR clears only when NF recovers past nf_error * nf_hysteresis, and a lower level
is reported only after the conditions for it held for ``clear_s``. Zones outside the
monitored operating range, and everything while Omega itself is outside it, are informational:
they are reported but never raise the level. Levels equal diagnostic_msgs/DiagnosticStatus
levels (OK 0, WARN 1, ERROR 2, STALE 3).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..units import RPM_PER_RAD_S, TWO_PI
from .decision import (MODE_FIELDS, ZONE_FIELDS, ZoneTable, decide_rows, load_kernels,
                       margin_entry)
from .levels import Level
from .settings import PredictionSettings
from .trend import SpeedTrend, Trend
from .zone_data import edge_decimals
from .zones import Zone, ZoneMap

__all__ = ['WarningRecord', 'ModeState', 'Decision', 'ResonancePredictor', 'margin_and_entry']

_LEVELS = tuple(Level)                  # Level by its value (the kernel's codes)



@dataclass
class WarningRecord:
    """Everything an engineer needs to act on one mode's state (all SI units, rpm for shafts).

    Attributes
    ----------
    mode : int
        1-based mode number (0: the overall record).
    label, level_name, message : str
        ``mode 3 (399 Hz)``, ``WARN``, what is wrong and where.
    level : int
        :class:`~gear_modal_ros.monitor.levels.Level` value.
    mode_frequency_hz, damping_ratio : float
        The basis eigenvalue's frequency [Hz] and damping ratio at Omega.
    zone_kind, cause : str
        The nearest relevant zone's kind and mechanism.
    stage : str
        A drivetrain's stage whose mesh harmonic the zone involves ('' for one stage).
    harmonic : int
        Its harmonic k.
    nf_now, nf_min_in_zone : float
        NF_(j,k) at Omega and the zone's minimum (parametric zones).
    zone_lo_rad_s, zone_hi_rad_s, zone_lo_rpm, zone_hi_rpm : float
        The zone in mesh frequency and in shaft rpm.
    omega_rad_s, shaft_rpm : float
        The smoothed mesh frequency and shaft speed.
    margin_rad_s, margin_pct : float
        Distance to the zone (negative: depth inside) [rad/s] and in % of Omega.
    rate_rad_s2, rate_sigma_rad_s2 : float
        Speed trend and its uncertainty [rad/s^2].
    time_to_entry_s : float
        Predicted time until the zone is entered (inf: not approaching).
    growth_rate_per_s : float
        Growth rate in an instability zone [1/s].
    stability_margin : float
        The principal region's margin (1 - the damping scale at its onset; NaN otherwise).
    eigenvalue_error_per_s : float
        Truncation error estimate of the mode's eigenvalue at Omega [1/s] (from the map).
    informational : bool
        Outside the monitored range: reported, never raising the level.
    model_hash : str
    info : list of str
        Informational findings.
    event : str
        ``approaching`` (entry predicted within horizon_s, or at the edge), ``entered`` (the
        first evaluation inside a zone), ``inside``, ``left`` (the first one outside again) or
        '' (none of these).
    event_zone : str
        The cause of the zone the event is about.
    zone_events : list of (str, Zone)
        Every zone entered or left at this evaluation: ``('entered', zone)``, ``('left', zone)``.
    """

    mode: int
    label: str
    level: int
    level_name: str
    message: str
    mode_frequency_hz: float
    damping_ratio: float
    zone_kind: str = ''
    harmonic: int = 0
    cause: str = ''
    stage: str = ''
    nf_now: float = float('nan')
    nf_min_in_zone: float = float('nan')
    zone_lo_rad_s: float = float('nan')
    zone_hi_rad_s: float = float('nan')
    zone_lo_rpm: float = float('nan')
    zone_hi_rpm: float = float('nan')
    omega_rad_s: float = float('nan')
    shaft_rpm: float = float('nan')
    margin_rad_s: float = float('inf')
    margin_pct: float = float('inf')
    rate_rad_s2: float = 0.0
    rate_sigma_rad_s2: float = float('inf')
    time_to_entry_s: float = float('inf')
    growth_rate_per_s: float = float('nan')
    stability_margin: float = float('nan')
    eigenvalue_error_per_s: float = float('nan')
    informational: bool = False
    model_hash: str = ''
    info: list = field(default_factory=list)
    event: str = ''
    event_zone: str = ''
    zone_events: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def margin_and_entry(zone: Zone, omega: float, rate: float, steady: bool
                     ) -> tuple[float, float, bool]:
    """Signed margin (positive outside, minus the depth inside), time to entry, inside flag.

    The time to entry is infinite when moving away or steady (no significant trend). The
    state machine's own rule (:func:`.decision.margin_entry`).
    """
    margin, tte, inside = margin_entry(zone.omega_lo_rad_s, zone.omega_hi_rad_s, float(omega),
                                       float(rate), bool(steady))
    return float(margin), float(tte), bool(inside)


@dataclass(eq=False)
class ModeState:
    """One mode's decision at one evaluation (:meth:`ResonancePredictor.decide`): cheap to
    make at every sample; its :class:`WarningRecord` is built only when it is needed (a level
    change, a zone event, a publication).

    Attributes
    ----------
    mode : int
    level, raw : Level
        The reported level (after the clear_s hold) and the one before the hold.
    t_s : float
        Evaluation time [s].
    trend : Trend or None
        The speed trend (None: STALE).
    zone_map : ZoneMap
        The map decided on.
    best : tuple or None
        The deciding zone: (key, zone, margin, time to entry, NF or NaN, level, informational).
    info : list of str
    event, event_zone : str
    zone_events : list of (str, Zone)
    stale_text : str
    inside : tuple of int
        The zones (indices in the map) Omega is inside.
    """

    mode: int
    level: Level
    raw: Level
    t_s: float
    trend: Trend | None
    zone_map: ZoneMap
    best: tuple | None = None
    info: list = field(default_factory=list)
    event: str = ''
    event_zone: str = ''
    zone_events: list = field(default_factory=list)
    stale_text: str = ''
    inside: tuple = ()


class Decision:
    """One evaluation of the predictor's state machine (:meth:`ResonancePredictor.decide_lazy`):
    the levels at once, the :class:`ModeState` objects when first asked for.

    Attributes
    ----------
    t_s : float
    trend : Trend or None
        None: STALE.
    modes : list of int
        The elastic modes, in the order of ``levels``.
    levels : ndarray of int, shape (modes,)
        Each mode's reported level.
    zones_changed : bool
        A zone was entered or left (so there are zone events).
    """

    def __init__(self, tab: ZoneTable, t_s: float, trend, res, zres, nf, was_inside, inside,
                 stale_text: str, horizon_s: float):
        self.t_s, self.trend, self._tab, self.modes = t_s, trend, tab, tab.modes
        self._res, self._zres, self._nf = res, zres, nf
        self._was, self._inside, self._stale_text = was_inside, inside, stale_text
        self._horizon_s = horizon_s
        self.levels = res[:, 1].astype(int)
        self.zones_changed = trend is not None and bool((was_inside != inside).any())
        self._states = None

    @property
    def states(self) -> list[ModeState]:
        """One :class:`ModeState` per elastic mode (built at the first access)."""
        if self._states is None:
            self._states = [self._state(i, mode) for i, mode in enumerate(self._tab.modes)]
        return self._states

    def _state(self, i: int, mode: int) -> ModeState:
        tab, tr, t = self._tab, self.trend, self.t_s
        zm = tab.zone_map
        if tr is None:
            return ModeState(mode, Level.STALE, Level.STALE, t, tr, zm,
                             stale_text=self._stale_text)
        res, zres, nf = self._res[i], self._zres, self._nf
        a, b = tab.mode_rows[i]
        zr = zres[a:b]
        info = [f'{tab.zones[a + z].cause}: {_LEVELS[int(zr[z, 2])].name} (outside monitored '
                'range)' for z in np.flatnonzero((zr[:, 4] != 0) & (zr[:, 2] > 0))]
        best = None
        if res[2] >= 0:
            z = int(res[2])
            margin, tte = float(zres[z, 0]), float(zres[z, 1])
            lev = _LEVELS[int(res[3])]
            best = ((int(lev), -tte, -margin), tab.zones[z], margin, tte, float(nf[z]), lev,
                    bool(zres[z, 4]))
        inside_now = set(tab.index[a:b][self._inside[a:b]].tolist())
        st = ModeState(mode, _LEVELS[int(res[1])], _LEVELS[int(res[0])], t, tr, zm, best,
                       info, inside=tuple(sorted(inside_now)))
        was = set(tab.index[a:b][self._was[a:b]].tolist())
        st.event, st.event_zone, st.zone_events = self._zone_event(zm, inside_now, was, st)
        return st

    def _zone_event(self, zm, inside_now: set, was: set, st: ModeState):
        """(event, zone cause, [(event, zone)]): the mode's event (entered, inside, left a
        zone, or approaching the state's zone) and every zone entered or left."""
        zones = zm.zones
        entered, left = sorted(inside_now - was), sorted(was - inside_now)
        every = [('entered', zones[i]) for i in entered] + [('left', zones[i]) for i in left]
        if entered:
            return 'entered', zones[entered[0]].cause, every
        if inside_now:
            return 'inside', zones[min(inside_now)].cause, every
        if left:
            return 'left', zones[left[0]].cause, every
        if st.best is not None and (st.best[3] <= self._horizon_s
                                    or st.level >= Level.WARN and not st.best[6]):
            return 'approaching', st.best[1].cause, every
        return '', '', every


class ResonancePredictor:
    """Turns timestamped mesh-frequency samples into graded per-mode states.

    ``add_speed(t, Omega)`` feeds a sample (invalid ones are refused and counted);
    ``evaluate(t_now)`` returns one :class:`WarningRecord` per elastic mode plus the overall one.

    Parameters
    ----------
    zone_map : ZoneMap
    settings : PredictionSettings or None
        Default: the defaults.
    mesh_per_shaft : float
        Omega per measured shaft speed (the wheel's teeth), for the rpm in the records.
    """

    def __init__(self, zone_map: ZoneMap, settings: PredictionSettings | None = None,
                 mesh_per_shaft: float = 1.0):
        self.settings = settings or PredictionSettings()
        self.zone_map = zone_map
        self.mesh_per_shaft = float(mesh_per_shaft)    # Omega per shaft speed: wheel teeth
        self.trend = SpeedTrend(self.settings.window_s, pairs=self.settings.trend_pairs)
        self.last_valid_t: float | None = None
        self.rejected = 0
        self.rejections: dict[str, int] = {}
        self.last_rejected: tuple | None = None
        self.recovered_after_gap = False
        self._last_accepted: tuple | None = None
        self._pending_jump: list = []
        self.accepted_jumps = 0
        self.last_trend: Trend | None = None
        self.segment_start_s: float | None = None   # the last time reversal (new_segment)
        # the state machine's arrays (decision.decide_rows): the zones that can warn, their
        # alarm bands, each mode's level and the start of its lower level (_ensure_table,
        # again after use())
        self._table: ZoneTable | None = None
        self._mstate: dict[int, tuple[float, float]] = {}  # mode -> (level, since): carried
        load_kernels()                          # not on the first sample's path

    def use(self, zone_map: ZoneMap, settings: PredictionSettings, mesh_per_shaft: float):
        """Continue with a new zone map and settings (a rebuilt model, changed thresholds).

        The speed trend, the sample validation state and each mode's level with its clear_s
        hold carry over, so a swap neither flaps a level nor restarts the warm-up; the alarm
        bands are reset because they refer to the old map's zones.
        """
        self.zone_map, self.settings = zone_map, settings
        self.mesh_per_shaft = float(mesh_per_shaft)
        self.trend.window_s = float(settings.window_s)
        self.trend.pairs = settings.trend_pairs
        self._save_levels()
        self._table = None

    # --- input
    def check_sample(self, t_s, omega_rad_s) -> str | None:
        """Why a sample is unusable (None if it is fine): not finite, negative (unless
        reversal is allowed), above the physical maximum, or a jump faster than the maximum
        acceleration from the newest accepted sample."""
        s = self.settings
        if isinstance(omega_rad_s, bool) or not isinstance(omega_rad_s, (int, float)):
            return 'not a number'
        if not math.isfinite(omega_rad_s):
            return 'not finite'
        if not (isinstance(t_s, (int, float)) and math.isfinite(t_s)):
            return 'bad timestamp'
        if omega_rad_s < 0 and not s.allow_reversal:
            return 'negative'
        if abs(omega_rad_s) > s.max_mesh_frequency_rad_s:
            return 'above maximum'
        last = self._last_accepted
        if last is not None and math.isfinite(s.max_accel_rad_s2):
            dt = abs(t_s - last[0])
            if dt > 0 and abs(omega_rad_s - last[1]) / dt > s.max_accel_rad_s2 and dt < s.stale_s:
                return 'jump'
        return None

    JUMP_CONFIRM = 5        # consistent samples that make a jump a new level (sensor swap)

    def _confirm_jump(self, t_s: float, omega: float) -> bool:
        """A jump repeated by JUMP_CONFIRM mutually consistent samples is real (a sensor swap,
        a restart at speed): accept the new level and have the tracker re-anchor."""
        p = self._pending_jump
        if p:
            dt = t_s - p[-1][0]
            if dt <= 0 or abs(omega - p[-1][1]) / dt > self.settings.max_accel_rad_s2:
                p.clear()
        p.append((t_s, omega))
        if len(p) < self.JUMP_CONFIRM:
            return False
        self.trend.clear()
        for t, w in p:
            self.trend.add(t, w)
        self._last_accepted = p[-1]
        self.last_valid_t = max(self.last_valid_t or t_s, t_s)
        self.recovered_after_gap = True
        self.accepted_jumps += 1
        p.clear()
        return True

    def add_speed(self, t_s: float, omega_rad_s: float) -> bool:
        """Feed a sample; invalid ones are counted by reason (``rejections``), kept in
        ``last_rejected`` and change nothing. Out-of-order and duplicate times are absorbed by
        the trend window (the newest value wins a duplicate)."""
        why = self.check_sample(t_s, omega_rad_s)
        if why == 'jump' and self._confirm_jump(t_s, float(omega_rad_s)):
            return True
        if why is None:
            self._pending_jump.clear()
            if not self.trend.add(t_s, float(omega_rad_s)):
                why = self.trend.refused
        if why is not None:
            self.rejected += 1
            self.rejections[why] = self.rejections.get(why, 0) + 1
            self.last_rejected = (t_s, omega_rad_s, why)
            return False
        if self.last_valid_t is not None and t_s - self.last_valid_t > self.settings.stale_s:
            self.recovered_after_gap = True       # the pipeline re-anchors the tracker
        if self._last_accepted is None or t_s >= self._last_accepted[0]:
            self._last_accepted = (t_s, float(omega_rad_s))
        self.last_valid_t = t_s if self.last_valid_t is None else max(self.last_valid_t, t_s)
        return True

    def new_segment(self, t_s: float):
        """Time went backwards to ``t_s`` (a looping ``/clock``, a bag whose log time jumps
        back): start a new segment. The trend, the sample validation and the holds of the
        levels (``clear_s``) refer to the old time line and start again; the levels carry
        over, so a warning stays until the new segment's samples clear it."""
        self.trend.clear()
        self._last_accepted = None
        self._pending_jump.clear()
        self.last_valid_t = None
        self.last_trend = None
        self.segment_start_s = t_s
        if self._table is not None:
            self._levels[:, 1] = np.nan
        self._mstate = {m: (lv, math.nan) for m, (lv, _) in self._mstate.items()}

    # --- output
    def _monitored(self, lo: float, hi: float) -> bool:
        mlo, mhi = self.settings.monitored_range(self.zone_map.omega_range)
        return hi >= mlo and lo <= mhi

    def monitored_zone(self, z: Zone) -> bool:
        """The zone can raise a level and overlaps the monitored range (else it is
        informational: a modulation zone always is)."""
        return z.monitorable and self._monitored(z.omega_lo_rad_s, z.omega_hi_rad_s)

    def label(self, mode: int, zone_map: ZoneMap | None = None) -> str:
        """``mode 3 (399 Hz)``: the mode and its time-invariant frequency."""
        zm = zone_map or self.zone_map
        return f'mode {mode} ({zm.reference_hz[mode - 1]:.0f} Hz)'

    def rpm(self, omega_rad_s: float) -> float:
        return omega_rad_s / self.mesh_per_shaft * RPM_PER_RAD_S

    def evaluate(self, t_now_s: float) -> tuple[list[WarningRecord], WarningRecord]:
        """Graded states at ``t_now_s``: one record per elastic mode and the overall one."""
        return self.records(self.decide(t_now_s))

    def decide(self, t_now_s: float) -> list[ModeState]:
        """The state machine's step at ``t_now_s`` (levels, alarm bands, zones inside): what
        :meth:`evaluate` does without building the records (:meth:`records` builds them
        from these states, any time later)."""
        return self.decide_lazy(t_now_s).states

    def decide_lazy(self, t_now_s: float) -> 'Decision':
        """:meth:`decide` with the :class:`ModeState` objects built only when asked for (the
        levels and whether a zone was entered or left are known at once)."""
        s = self.settings
        stale = self.last_valid_t is None or t_now_s - self.last_valid_t > s.stale_s
        tr: Trend | None = None if stale else self.trend.estimate()
        self.last_trend = tr
        tab = self._ensure_table()
        row, out_m, out_z = self._row
        row[0, 0], row[0, 5] = t_now_s, tr is None
        if tr is not None:
            row[0, 1:5] = (tr.omega_rad_s, tr.rate_rad_s2, tr.steady,
                           tr.samples < self.trend.min_samples)
        nf = tab.nf_inside(tr.omega_rad_s) if tr is not None else self._no_nf
        decide_rows(tab.table, self._params, row, nf, self._near, self._levels, out_m, out_z)
        was = self._inside_rows
        if tr is not None:
            self._inside_rows = out_z[0, :, 3] != 0
        return Decision(tab, t_now_s, tr, out_m[0].copy(), out_z[0].copy(), nf[0].copy(), was,
                        self._inside_rows, self._stale_text(t_now_s) if tr is None else '',
                        s.horizon_s)

    def _ensure_table(self) -> ZoneTable:
        """The kernel's zone table for the map in use (built after :meth:`use`); the modes'
        levels and holds carry over, the alarm bands start clear."""
        if self._table is None:
            zm, s = self.zone_map, self.settings
            self._table = ZoneTable(zm, list(zm.modes), self._relevant_zones())
            self._near = np.zeros(len(self._table), np.int8)
            self._params = np.array([s.alarm_deadband_rad_s, s.alarm_deadband_frac,
                                     s.nf_error, s.nf_hysteresis, s.horizon_s, s.clear_s,
                                     *s.monitored_range(zm.omega_range)], float)
            self._levels = np.array([self._mstate.get(m, (-1.0, math.nan))
                                     for m in self._table.modes], float).reshape(-1, 2)
            nz, nm = len(self._table), len(self._table.modes)
            self._row = (np.zeros((1, 6)), np.zeros((1, nm, len(MODE_FIELDS))),
                         np.zeros((1, nz, len(ZONE_FIELDS))))
            self._no_nf = np.full((1, nz), np.nan)
            self._inside_rows = np.zeros(nz, bool)       # the zones Omega was inside
        return self._table

    def _save_levels(self):
        """Keep each mode's level and hold across a table rebuild."""
        if self._table is not None:
            self._mstate.update({m: (float(lv), float(since)) for m, (lv, since)
                                 in zip(self._table.modes, self._levels)})

    def _relevant_zones(self) -> dict[int, list]:
        """Per mode, the zones that can warn: [(index, zone, in the monitored range)] (a
        principal region with damping to spare never does)."""
        out: dict[int, list] = {m: [] for m in self.zone_map.modes}
        for zi, z in enumerate(self.zone_map.zones):
            if z.mode in out and not (z.kind == 'principal'
                                      and z.margin >= self.settings.margin_warn):
                out[z.mode].append((zi, z, self.monitored_zone(z)))
        return out

    def records(self, states: list[ModeState]) -> tuple[list[WarningRecord], WarningRecord]:
        """The records of :meth:`decide`'s states: one per mode and the overall one."""
        recs = [self.record(st) for st in states]
        return recs, self._overall(recs, states[0].zone_map if states else self.zone_map)

    def record(self, st: ModeState) -> WarningRecord:
        """One mode's :class:`WarningRecord` from its state (the map it was decided on)."""
        zm, mode = st.zone_map, st.mode
        label = self.label(mode, zm)
        if st.trend is None:
            lam0 = complex(zm.eigenvalues[0, mode - 1])
            return WarningRecord(mode, label, int(Level.STALE), Level.STALE.name, st.stale_text,
                                 zm.reference_hz[mode - 1], -lam0.real / abs(lam0),
                                 model_hash=zm.model_hash)
        tr = st.trend
        om = tr.omega_rad_s
        lam = zm.eigenvalue_at(mode, om)
        rec = WarningRecord(mode, label, int(st.level), st.level.name, '',
                            abs(lam.imag) / TWO_PI, -lam.real / abs(lam),
                            omega_rad_s=om, shaft_rpm=self.rpm(om), rate_rad_s2=tr.rate_rad_s2,
                            rate_sigma_rad_s2=tr.rate_sigma_rad_s2, model_hash=zm.model_hash,
                            info=list(st.info), eigenvalue_error_per_s=zm.error_at(mode, om))
        if st.best is not None:
            _, z, margin, tte, nf_now, lev, informational = st.best
            if z.kind in ('parametric', 'modulation') and math.isnan(nf_now):
                nf_now = zm.zone_nf(z, om)
            rec.zone_kind, rec.harmonic, rec.cause = z.kind, z.harmonic, z.cause
            rec.stage = z.stage
            rec.nf_now, rec.nf_min_in_zone = nf_now, z.nf_min
            rec.zone_lo_rad_s, rec.zone_hi_rad_s = z.omega_lo_rad_s, z.omega_hi_rad_s
            rec.zone_lo_rpm = self.rpm(z.omega_lo_rad_s)
            rec.zone_hi_rpm = self.rpm(z.omega_hi_rad_s)
            # a percentage of a near-zero Omega says nothing: none below 1 rad/s
            rec.margin_rad_s = margin
            rec.margin_pct = 100.0 * margin / om if om >= 1.0 else math.nan
            rec.time_to_entry_s, rec.growth_rate_per_s = tte, z.growth_rate_per_s
            rec.stability_margin = z.margin
            rec.informational = informational
        rec.event, rec.event_zone, rec.zone_events = st.event, st.event_zone, st.zone_events
        rec.message = self._message(rec, st.raw)
        if tr.samples < self.trend.min_samples:
            rec.message += f' (warming up: {tr.samples} samples)'
        return rec

    def _stale_text(self, t_now_s: float) -> str:
        if self.last_valid_t is None and self.segment_start_s is not None:
            return (f'no valid speed since the time went back '
                    f'({t_now_s - self.segment_start_s:.1f} s)')
        if self.last_valid_t is None:
            return 'no speed sample yet'
        return f'no valid speed for {t_now_s - self.last_valid_t:.1f} s'

    def _margin(self, rec: WarningRecord) -> str:
        """The margin to the zone in mesh frequency and in shaft speed."""
        return (f'margin {rec.margin_rad_s:.1f} rad/s, '
                f'{rec.margin_rad_s / self.mesh_per_shaft * RPM_PER_RAD_S:.2f} rpm')

    def _message(self, rec: WarningRecord, raw: Level) -> str:
        if rec.zone_kind == '':
            return 'no zone of this mode in the map'
        d = edge_decimals(rec.zone_lo_rad_s, rec.zone_hi_rad_s)
        dr = edge_decimals(rec.zone_lo_rpm, rec.zone_hi_rpm)
        where = (f'zone {rec.zone_lo_rad_s:.{d}f}-{rec.zone_hi_rad_s:.{d}f} rad/s '
                 f'({rec.zone_lo_rpm:.{dr}f}-{rec.zone_hi_rpm:.{dr}f} rpm)')
        if rec.time_to_entry_s == 0:
            state = 'inside'
            if rec.zone_kind in ('parametric', 'modulation'):
                state += f', NF {rec.nf_now:.2f}'
            if rec.zone_kind == 'instability':
                state += f', growth {rec.growth_rate_per_s:.3g} 1/s'
            if rec.zone_kind == 'principal':
                state += (f', stability margin {rec.stability_margin:.2f} (the excitation '
                          f'consumes {100 * (1 - rec.stability_margin):.0f} % of the damping)')
        elif math.isfinite(rec.time_to_entry_s):
            state = f'entry in {rec.time_to_entry_s:.1f} s ({self._margin(rec)})'
        elif raw >= Level.WARN:
            state = f'at the zone edge ({self._margin(rec)})'
        else:
            state = f'{self._margin(rec)}, not approaching'
        hold = ' (holding until clear)' if raw < rec.level else ''
        return f'{rec.cause}; {where}; {state}{hold}'

    def _overall(self, records: list[WarningRecord], zone_map: ZoneMap) -> WarningRecord:
        if not records:
            return WarningRecord(0, 'overall', 0, 'OK', 'no elastic modes', math.nan, math.nan,
                                 model_hash=zone_map.model_hash)
        worst = max(records, key=lambda r: (r.level, -r.time_to_entry_s))
        n_bad = sum(r.level > 0 for r in records)
        # the worst mode's record as the overall one; the zone events stay with their mode
        rec = replace(worst, mode=0, label='overall', info=list(worst.info), zone_events=[])
        rec.message = (f'{worst.label}: {worst.message}' if worst.level > 0
                       else f'all {len(records)} modes OK')
        if n_bad > 1:
            rec.message += f' (+{n_bad - 1} more modes not OK)'
        return rec
