"""The live node monitors the whole GRC 750 kW drivetrain from one speed topic over DDS."""
import time

import numpy as np

from live_node import LiveNode
from rosbag_check import level_of, rosbags_messages

STAGES = ('planetary', 'intermediate', 'high_speed')


def test_drivetrain_ramp_warns_for_a_zone_of_each_stage(tmp_path):
    """A rotor-speed ramp 0.50 -> 0.96 rad/s (planetary Omega 49.5..95 rad/s) passes the
    planetary stage's principal tongue 2 w3 = Omega_p (59.3 rad/s), the high-speed stage's
    1 x mesh = 207 Hz (70.5..73.4) and the intermediate stage's 3 x mesh = 207 Hz
    (90.0..93.6): each stage's zone raises a WARN (or worse) named with its stage, the
    eigenvalue topic carries one row per stage and the cross-stage NF topic the lattice of
    the intermediate x high-speed pair."""
    extra = {'model_file': 'grc750_drivetrain.yaml', 'harmonics': 10,
             'speed_ratios': [1.0], 'speed_units': ['rad/s'],
             'zone_min_rad_s': 45.0, 'zone_max_rad_s': 100.0, 'zone_step_rad_s': 2.0,
             'monitored_min_rad_s': 45.0, 'monitored_max_rad_s': 100.0,
             'max_mesh_frequency_rad_s': 400.0, 'max_accel_rad_s2': 100.0,
             'alarm_deadband_rad_s': 0.5, 'alarm_deadband_frac': 0.005,
             'omega_deadband_rad_s': 0.5, 'hardware_id': 'grc750',
             'cross_stage_pairs': ['intermediate:high_speed'], 'lattice_harmonics': 2}
    live = LiveNode(tmp_path, tmp_path / 'out', 31, extra=extra)
    try:
        # 20 s at 50 Hz: ~4 s of trend before the planetary tongue (the first zone)
        rotor = np.linspace(0.50, 0.96, 1000)
        live.send(rotor, dt=0.02)
        time.sleep(1.0)
    finally:
        live.close()
    warned = {}
    for m in live.diags:
        for s in m.status:
            kv = {v.key: v.value for v in s.values}
            if level_of(s) >= 1 and kv.get('stage') in STAGES and \
                    kv.get('zone_kind') != 'modulation' and 'mode' in s.name:
                warned.setdefault(kv['stage'], set()).add((s.name.split(': ')[1],
                                                            kv['zone_kind'], kv['harmonic']))
    assert set(warned) == set(STAGES), (warned, open(live.log.name).read()[-3000:])
    assert ('mode 3 (5 Hz)', 'principal', '1') in warned['planetary']
    assert ('mode 5 (207 Hz)', 'forced', '1') in warned['high_speed']
    assert ('mode 5 (207 Hz)', 'forced', '3') in warned['intermediate']
    causes = {kv.value for m in live.diags for s in m.status for kv in s.values
              if kv.key == 'cause' and kv.value}
    assert any(c.startswith('planetary stage: 2 w3 = Omega') for c in causes)
    assert all(s.hardware_id == 'grc750' for s in live.diags[-1].status)
    # the recorded basis: [stage][mode][re, im], each stage at its own Omega_s
    bag = next((tmp_path / 'out').glob('gear_modal_*')) / 'bag'
    msgs, _ = rosbags_messages(bag)
    topic = next(t for t in msgs if t.endswith('/basis_eigenvalues'))
    _, last = msgs[topic][-1]
    dims = last.layout.dim
    assert dims[0].label == 'stage:' + ','.join(STAGES) and dims[0].size == 3
    lam = np.asarray(last.data).reshape([d.size for d in dims])
    mesh = [m.data for _, m in msgs[next(t for t in msgs if t.endswith('/mesh_frequency'))]]
    assert 45.0 < mesh[-1] < 96.0
    # the stages share the modes: the 207 Hz mode's frequency within 1 % in all three
    f5 = np.abs(lam[:, 4, 1]) / (2 * np.pi)
    assert np.all(np.abs(f5 - 207.0) < 3.0), f5
    # the two-frequency NF of the pair: [pair][elastic mode][lattice point], 1 at the origin
    _, cross = msgs[next(t for t in msgs if t.endswith('/cross_stage_nf'))][-1]
    dims = cross.layout.dim
    assert dims[0].label == 'pair:intermediate:high_speed'
    assert [d.size for d in dims] == [1, 20, 25]
    nf = np.asarray(cross.data).reshape(1, 20, 25)
    np.testing.assert_allclose(nf[0, :, 12], 1.0)
    assert np.all(nf > 1.0 - 1e-9)            # the GRC has no cross-stage zone (README)
