"""A synthetic but realistic turbine run as a rosbag2 MCAP bag (``gear-modal make-demo-bag``).

Mesh frequency profile (paper case, wheel z = 95): start-up from standstill to 560 rad/s, a
dwell just below the mode-3 combination zone (w3 + 2 Omega = w5 at ~585 rad/s) with turbulence,
a ramp through the zone, gusts around the operating point near the 2 x mesh = 399 Hz forced
coincidence (~1252 rad/s), nominal operation at 1357.59 rad/s, and a shutdown. Published as

- ``/rotor_speed`` std_msgs/Float64, wheel-shaft speed in rpm (primary), and
- ``/generator/joint_states`` sensor_msgs/JointState, joint ``pinion_shaft``, rad/s,

both with 0.2 % measurement noise at ``rate_hz``. :func:`write_drivetrain_bag` writes the GRC
750 kW drivetrain's run (one rotor-speed topic, a zone of each stage on the way).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header

from ..io.bag import BagWriter
from ..io.resources import config_path
from ..units import RPM_PER_RAD_S, TWO_PI
from .messages import stamp

WHEEL_TEETH, PINION_TEETH = 95, 22


def mesh_profile(t: np.ndarray, seed: int = 0) -> np.ndarray:
    """Omega(t) in rad/s for the demo run (total 240 s)."""
    rng = np.random.default_rng(seed)
    knots_t = [0, 30, 70, 80, 100, 140, 150, 200, 225, 240]
    knots_w = [0, 560, 560, 575, 600, 1240, 1250, 1357.59, 1357.59, 100]
    w = np.interp(t, knots_t, knots_w)
    # turbulence: slow gusts (band-limited noise) scaled with speed, strongest in 140..200 s
    n = len(t)
    g = np.convolve(rng.standard_normal(n + 400), np.hanning(401) / np.hanning(401).sum(),
                    mode='valid')[:n]
    g = g / max(np.abs(g).max(), 1e-9)
    amp = np.where((t > 140) & (t < 200), 25.0, np.where((t > 30) & (t < 70), 4.0, 2.0))
    return np.maximum(w + amp * g * (w > 50), 0.0)


def write_demo_bag(directory, duration_s: float = 240.0, rate_hz: float = 20.0,
                   start_ns: int = 1_700_000_000_000_000_000, seed: int = 0,
                   speed_scale: float = 1.0) -> dict:
    """Write the demo run (its speeds times ``speed_scale``) to a new bag directory;
    returns the messages per topic."""
    rng = np.random.default_rng(seed + 1)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    omega = mesh_profile(t, seed) * speed_scale
    wheel_rad_s = omega / WHEEL_TEETH
    pinion_rad_s = wheel_rad_s * WHEEL_TEETH / PINION_TEETH
    counts = {'/rotor_speed': 0, '/generator/joint_states': 0}
    with BagWriter(directory) as bag:
        for ti, wr, wp in zip(t, wheel_rad_s, pinion_rad_s):
            t_ns = start_ns + int(round(ti * 1e9))
            rpm = wr * RPM_PER_RAD_S * (1 + 0.002 * rng.standard_normal())
            bag.write('/rotor_speed', 'std_msgs/msg/Float64', serialize_message(Float64(
                data=float(rpm))), t_ns, reliable=False)
            js = JointState(header=Header(stamp=stamp(t_ns), frame_id='gearbox'),
                            name=['pinion_shaft'], position=[float(wp * ti % TWO_PI)],
                            velocity=[float(wp * (1 + 0.002 * rng.standard_normal()))],
                            effort=[0.0])
            bag.write('/generator/joint_states', 'sensor_msgs/msg/JointState',
                      serialize_message(js), t_ns + 1000, reliable=False)
            counts['/rotor_speed'] += 1
            counts['/generator/joint_states'] += 1
    return counts


def rotor_profile(t: np.ndarray, seed: int = 0) -> np.ndarray:
    """Rotor speed (t) in rad/s of the GRC drivetrain demo (total 250 s): a start-up with a
    slow pass through the planetary stage's principal tongue 2 w3 = Omega_p (rotor 0.599
    rad/s), ramps through the high-speed stage's 1 x mesh = 207 Hz (0.71..0.74) and the
    intermediate stage's 3 x mesh = 207 Hz (0.91..0.95) forced coincidences and the
    high-speed stage's principal tongue 2 w5 = Omega_hs (1.453), rated speed (2.314 rad/s,
    22.1 rpm) with gusts, and a shutdown."""
    rng = np.random.default_rng(seed)
    knots_t = [0, 20, 60, 90, 120, 160, 220, 250]
    knots_w = [0.0, 0.5, 0.66, 1.0, 1.5, 2.314, 2.314, 0.3]
    w = np.interp(t, knots_t, knots_w)
    n = len(t)
    g = np.convolve(rng.standard_normal(n + 400), np.hanning(401) / np.hanning(401).sum(),
                    mode='valid')[:n]
    g = g / max(np.abs(g).max(), 1e-9)
    amp = np.where((t > 160) & (t < 220), 0.03, 0.002)       # gusts at rated speed
    return np.maximum(w + amp * g * (w > 0.2), 0.0)


def write_drivetrain_bag(directory, duration_s: float = 250.0, rate_hz: float = 20.0,
                         start_ns: int = 1_700_000_000_000_000_000, seed: int = 0) -> dict:
    """Write the GRC drivetrain demo run (:func:`rotor_profile`) to a new bag directory:
    ``/rotor_speed`` std_msgs/Float64 in rotor rpm with 0.2 % measurement noise (the one
    speed topic of ``config/grc750_monitor.yaml``); returns the messages per topic."""
    rng = np.random.default_rng(seed + 1)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    rotor = rotor_profile(t, seed)
    with BagWriter(directory) as bag:
        for ti, wr in zip(t, rotor):
            rpm = wr * RPM_PER_RAD_S * (1 + 0.002 * rng.standard_normal())
            bag.write('/rotor_speed', 'std_msgs/msg/Float64', serialize_message(Float64(
                data=float(rpm))), start_ns + int(round(ti * 1e9)), reliable=False)
    return {'/rotor_speed': len(t)}


#: the demo fleet: turbine -> (speed scale, seeds of its bags); T02 runs ~1 % slower (its dwell
#: sits at the mode-3 combination zone), T03 4 % faster (its gusts reach the 3 x mesh zone)
DEMO_FLEET = {'T01': (1.0, (11, 12)), 'T02': (0.99, (21, 22)), 'T03': (1.04, (31, 32))}


def write_demo_fleet(directory, rate_hz: float = 10.0) -> Path:
    """A synthetic fleet (``gear-modal make-demo-fleet``): :data:`DEMO_FLEET`'s turbines with
    two days each, one day apart, a damaged third bag of T03 (its MCAP file overwritten by
    noise: not readable) and ``fleet.yaml`` listing them with the monitor's parameters.

    Returns
    -------
    Path
        The fleet file.
    """
    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    day_ns = 86_400_000_000_000
    for turbine, (scale, seeds) in DEMO_FLEET.items():
        for d, seed in enumerate(seeds):
            write_demo_bag(root / turbine / f'day_{d + 1}', 240.0, rate_hz,
                           1_700_000_000_000_000_000 + d * day_ns, seed, scale)
    bad = root / 'T03' / 'day_3'
    write_demo_bag(bad, 60.0, rate_hz, seed=33)
    for f in bad.glob('*.mcap'):
        f.write_bytes(np.random.default_rng(3).bytes(f.stat().st_size))
    params = config_path('monitor.yaml')
    fleet = root / 'fleet.yaml'
    fleet.write_text(f"""# the demo fleet (gear-modal make-demo-fleet); paths relative to this file
params: {params}
turbines:
  T01:
    bags: [T01/day_*]
  T02:
    bags: [T02/day_*]
  T03:
    bags: [T03/day_*]          # day_3 is damaged: reported as failed, the others go on
""")
    return fleet
