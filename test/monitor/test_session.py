"""The monitoring session: one sample loop for node and replay, builds off the sample path."""
import threading

import numpy as np
import pytest

from gear_modal_ros.errors import ModelError
from gear_modal_ros.monitor.levels import Level
from gear_modal_ros.monitor.session import (BackgroundBuilds, InlineBuilds, MonitorBuild,
                                            MonitorSession)
from gear_modal_ros.monitor.settings import MonitorSettings
from synthetic import synthetic_map

SETTINGS = MonitorSettings.from_flat({
    'harmonics': 3, 'speed_units': ['rad/s'], 'speed_ratios': [1.0 / 95.0],
    'stale_s': 1.0, 'window_s': 2.0, 'evaluate_period_s': 0.0, 'basis_period_s': 0.0})


class Sink:
    """Records what a session produces."""

    def __init__(self):
        self.steps, self.bases, self.builds, self.events, self.omegas = [], [], [], [], []
        self.rejected = []

    def on_omega(self, t_ns, omega):
        self.omegas.append(omega)

    def on_step(self, t_ns, step):
        self.steps.append(step)

    def on_basis(self, t_ns, basis):
        self.bases.append(basis)

    def on_build(self, build):
        self.builds.append(build)

    def on_event(self, severity, text):
        self.events.append((severity, text))

    def on_rejected(self, running, why):
        self.rejected.append((running, why))


class Builder:
    """A build strategy returning the synthetic map; ``gate`` holds it until released."""

    def __init__(self, model, fail=False):
        self.model, self.fail, self.calls = model, fail, []
        self.gate = threading.Event()
        self.gate.set()

    def __call__(self, settings, model, torque_N_m):
        self.calls.append((settings, model, torque_N_m))
        self.gate.wait(30)
        if self.fail:
            raise ModelError('bad.yaml: inertia_kg_m2 = -1: must be positive')
        return MonitorBuild(model or self.model, synthetic_map(), settings, torque_N_m)


def session(paper_model, builds=None, builder=None):
    sink = Sink()
    first = MonitorBuild(paper_model, synthetic_map(), SETTINGS)
    s = MonitorSession(first, builder or Builder(paper_model), sink, builds or InlineBuilds())
    return s, sink


def feed(s, t0_s, n, omega_rad_s=600.0, dt_s=0.05):
    for i in range(n):
        # rad/s at the wheel shaft * 95 teeth = Omega; the source ratio is 1/95
        s.feed_sample(int((t0_s + i * dt_s) * 1e9), omega_rad_s)


def test_samples_give_states_basis_and_the_mesh_frequency(paper_model):
    s, sink = session(paper_model)
    feed(s, 0.0, 20)
    assert len(sink.steps) == 20 and sink.omegas[-1] == pytest.approx(600.0)
    assert sink.bases and sink.bases[0].omega_rad_s == pytest.approx(600.0)
    assert sink.steps[-1].overall.level == Level.OK


def test_silence_is_stale_on_tick(paper_model):
    s, sink = session(paper_model)
    s.tick(0)
    assert sink.steps[-1].overall.level == Level.STALE          # no sample yet
    feed(s, 1.0, 10)
    s.tick(int(1.6e9))
    assert sink.steps[-1].overall.level != Level.STALE and len(sink.steps) == 11
    s.tick(int(3.0e9))                                           # 1.55 s after the last
    assert sink.steps[-1].overall.level == Level.STALE


def test_threshold_change_applies_without_a_build(paper_model):
    builder = Builder(paper_model)
    s, sink = session(paper_model, builder=builder)
    assert s.apply_settings(SETTINGS.replace(horizon_s=7.0, nf_error=0.2)) == 'applied'
    assert not builder.calls and s.pipe.predictor.settings.horizon_s == 7.0


def test_background_build_is_swapped_in_between_samples(paper_model):
    builder = Builder(paper_model)
    builder.gate.clear()
    s, sink = session(paper_model, BackgroundBuilds(), builder)
    feed(s, 0.0, 10)
    assert s.apply_settings(SETTINGS.replace(nf_warn=0.9)) == 'building'
    feed(s, 0.5, 40)                        # monitoring goes on while the build waits
    assert s.building and len(sink.steps) == 50 and not sink.builds
    builder.gate.set()
    assert s.wait_for_builds(30)
    assert sink.builds and s.settings.zones.nf_warn == 0.9
    assert s.pipe.settings.zones.nf_warn == 0.9
    trend_before = len(s.pipe.predictor.trend)
    feed(s, 2.5, 1)
    assert len(s.pipe.predictor.trend) == trend_before + 1     # the trend carried over
    assert s.input_status(int(2.6e9))[2]['model_builds'] == 1
    s.close()


def test_requests_during_a_build_are_merged_into_one(paper_model):
    builder = Builder(paper_model)
    builder.gate.clear()
    s, _ = session(paper_model, BackgroundBuilds(), builder)
    s.apply_settings(SETTINGS.replace(nf_warn=0.9))
    s.apply_settings(SETTINGS.replace(nf_warn=0.8))
    s.apply_settings(SETTINGS.replace(nf_warn=0.7, model_file='other.yaml'))
    builder.gate.set()
    assert s.wait_for_builds(30)
    # the first build, then one for the newest settings that reloads the model file
    assert [c[0].zones.nf_warn for c in builder.calls] == [0.9, 0.7]
    assert builder.calls[1][1] is None
    assert s.pipe.settings.zones.nf_warn == 0.7
    s.close()


def test_a_failed_build_keeps_the_running_model_and_says_why(paper_model):
    builder = Builder(paper_model, fail=True)
    s, sink = session(paper_model, builder=builder)
    zmap = s.zone_map
    s.apply_settings(SETTINGS.replace(nf_warn=0.9))
    assert s.zone_map is zmap and not s.building
    assert sink.events[-1][0] == 'error' and 'must be positive' in sink.events[-1][1]
    # the settings that needed the build are not in effect: the session says so, goes back
    assert s.settings.zones.nf_warn == SETTINGS.zones.nf_warn
    assert sink.rejected and sink.rejected[-1][0].zones.nf_warn == SETTINGS.zones.nf_warn
    feed(s, 0.0, 5)
    assert sink.steps                                            # still monitoring
    values = s.input_status(int(1e9))[2]
    assert 'must be positive' in values['model_rebuild_error']


def test_load_change_rebuilds_at_the_new_torque(paper_model):
    from conftest import CONFIG
    from gear_modal_ros.model.loader import load_model
    builder = Builder(paper_model)
    s, sink = session(paper_model, builder=builder)
    s.feed_torque(0, 1000.0)                 # the paper case has no load tables: no rebuild
    assert not builder.calls and s.torque['last_N_m'] == 1000.0
    s.feed_torque(0, float('nan'))
    assert s.torque['rejected'] == 1
    geared = load_model(CONFIG / 'paper_gear_data.yaml')      # stiffness tables over the load
    ref = geared.pinion_torque_N_m
    s, sink = session(geared, builder=Builder(geared))
    s.feed_torque(0, -1.05 * ref)            # within torque_rebuild_fraction (10 %): kept
    assert not sink.builds
    s.feed_torque(0, -0.5 * ref)             # |torque| is the load
    assert sink.builds[-1].torque_N_m == pytest.approx(0.5 * ref)
    assert s.torque['rebuilds'] == 1 and 'load moved' in sink.events[0][1]


def test_secondary_sources_are_compared_not_monitored(paper_model):
    settings = SETTINGS.replace(speed_topics=['/a', '/b'], speed_units=['rad/s', 'rad/s'],
                                speed_ratios=[1.0 / 95.0, 1.0 / 95.0],
                                speed_types=['std_msgs/msg/Float64'] * 2,
                                speed_joint_names=['', ''])
    first = MonitorBuild(paper_model, synthetic_map(), settings)
    sink = Sink()
    s = MonitorSession(first, Builder(paper_model), sink)
    for i in range(10):
        t = int(i * 0.05e9)
        s.feed_sample(t, 600.0, 0)
        s.feed_sample(t, 630.0, 1)
    assert len(sink.steps) == 10
    level, msg, values = s.input_status(int(0.5e9))
    assert level == Level.WARN and 'disagree by 5.0 %' in msg
    assert values['max_relative_difference'] == pytest.approx(0.05)
    assert np.isclose(sink.omegas[-1], 600.0)


def test_thresholds_apply_at_once_even_when_the_map_is_rebuilt(paper_model):
    builder = Builder(paper_model)
    builder.gate.clear()
    s, _ = session(paper_model, BackgroundBuilds(), builder)
    s.apply_settings(SETTINGS.replace(nf_warn=0.9, horizon_s=7.0))
    assert s.building and s.pipe.predictor.settings.horizon_s == 7.0
    assert s.pipe.settings.zones.nf_warn == SETTINGS.zones.nf_warn     # the old map's
    builder.gate.set()
    assert s.wait_for_builds(30) and s.pipe.settings.zones.nf_warn == 0.9
    s.close()


def test_a_silent_secondary_source_is_its_own_warning(paper_model):
    s, _ = _two_sources(paper_model)
    feed(s, 0.0, 10)                                      # only the primary speaks
    level, msg, _ = s.input_status(int(0.5e9))
    assert level == Level.OK                              # within stale_s (1 s)
    feed(s, 0.5, 20)
    level, msg, values = s.input_status(int(1.5e9))
    assert level == Level.WARN and msg == '/gen/joint_states: no sample yet (1.5 s)'
    for i in range(3):
        s.feed_sample(int((1.5 + 0.05 * i) * 1e9), 600.0, 1)
    assert s.input_status(int(1.6e9))[0] == Level.OK
    level, msg, _ = s.input_status(int(3.0e9))
    assert level == Level.WARN and msg == '/gen/joint_states: no samples for 1.4 s'


def test_a_threshold_change_during_a_failing_build_keeps_the_map_settings(paper_model):
    """Review case: a zone change is building, a threshold changes meanwhile, the build fails:
    the zone settings in service (and reported back) are the old map's, the threshold stays."""
    builder = Builder(paper_model, fail=True)
    builder.gate.clear()
    s, sink = session(paper_model, BackgroundBuilds(), builder)
    s.apply_settings(SETTINGS.replace(zone_step_rad_s=1.0))
    assert s.apply_settings(SETTINGS.replace(zone_step_rad_s=1.0, horizon_s=9.0)) == 'applied'
    assert s.pipe.settings.zones.zone_step_rad_s == SETTINGS.zones.zone_step_rad_s
    builder.gate.set()
    assert s.wait_for_builds(30)
    assert s.settings.zones.zone_step_rad_s == SETTINGS.zones.zone_step_rad_s
    assert s.settings.prediction.horizon_s == 9.0
    running, why = sink.rejected[-1]
    assert running.zones.zone_step_rad_s == SETTINGS.zones.zone_step_rad_s and why


def _two_sources(paper_model):
    settings = SETTINGS.replace(speed_topics=['/a', '/gen/joint_states'],
                                speed_units=['rad/s', 'rad/s'],
                                speed_ratios=[1.0 / 95.0, 1.0 / 95.0],
                                speed_types=['std_msgs/msg/Float64'] * 2,
                                speed_joint_names=['', ''])
    sink = Sink()
    return MonitorSession(MonitorBuild(paper_model, synthetic_map(), settings),
                          Builder(paper_model), sink), sink


def test_one_input_problem_never_hides_another(paper_model):
    """A silent secondary source, a foreign publisher on the primary, overload, samples not
    used: all in the message, the worst first, and each in the values."""
    s, _ = _two_sources(paper_model)
    feed(s, 0.0, 40)
    s.external_problems['/a'] = '/a: /x/spoof publishes std_msgs/msg/String (not received)'
    s.count('wrong type std_msgs/msg/String', 3, t_s=1.9)
    s.count('dropped_overload', 2)
    level, msg, values = s.input_status(int(2.0e9))
    assert level == Level.WARN
    for part in ('/gen/joint_states: no sample yet (2.0 s)', '/x/spoof publishes',
                 'overloaded: 2 samples', '3 input messages not used (wrong type '
                 'std_msgs/msg/String 3)'):
        assert part in msg, msg
    assert values['wrong_type_std_msgs_msg_String'] == 3 and values['not_used'] == 5


def test_time_going_back_on_samples_is_a_new_segment(paper_model):
    s, sink = session(paper_model)
    feed(s, 100.0, 40, omega_rad_s=600.0)                 # 100..102 s
    assert sink.steps[-1].overall.level == Level.OK
    feed(s, 70.0, 40, omega_rad_s=610.0)                  # the clock loops back 32 s
    assert [round(b, 2) for _, b in s.time_reversals] == [31.95]
    assert s.pipe.predictor.rejected == 0                 # no sample of the new line refused
    est = s.pipe.predictor.trend.estimate()
    assert est.omega_rad_s == pytest.approx(610.0) and est.samples == 40
    assert sink.steps[-1].t_s == pytest.approx(71.95)     # evaluated on the new time line
    assert any(sev == 'warn' and 'time went back 31.950 s' in t for sev, t in sink.events)
    level, msg, values = s.input_status(int(72e9))
    assert level == Level.WARN and 'time went back 32.0 s (1 time reversal' in msg
    assert values['time_reversals'] == 1
    assert s.input_status(int(90e9))[0] == Level.OK       # RECENT_S later: counted, OK
    assert s.input_status(int(90e9))[2]['time_reversals'] == 1


def test_a_clock_going_back_without_samples_is_stale_with_its_reason(paper_model):
    """A looping /clock while the speed publisher is silent: STALE from the reversal on,
    saying why, never frozen at the last speed."""
    s, sink = session(paper_model)
    feed(s, 100.0, 40)
    s.tick(int(102.5e9))
    assert sink.steps[-1].overall.level == Level.OK
    s.tick(int(60.0e9))                                   # /clock went back 42.5 s
    rec = sink.steps[-1].overall
    assert rec.level == Level.STALE and 'since the time went back' in rec.message
    s.tick(int(61.5e9))
    assert sink.steps[-1].overall.level == Level.STALE and len(s.time_reversals) == 1
