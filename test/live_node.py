"""Test helpers for a live monitor node: a parameter file and a node in a subprocess over DDS."""
import os
import signal
import subprocess
import sys
import threading
import time

import yaml

from conftest import ROOT


def params(tmp_path):
    p = {'gear_modal_monitor': {'ros__parameters': {
        'harmonics': 3, 'speed_topics': ['/test/speed'], 'speed_types': ['std_msgs/msg/Float64'],
        'speed_units': ['rad/s'], 'speed_ratios': [1.0 / 95.0], 'speed_joint_names': [''],
        'horizon_s': 5.0, 'stale_s': 1.0, 'clear_s': 1.0, 'window_s': 2.0,
        'zone_min_rad_s': 450.0, 'zone_max_rad_s': 700.0, 'zone_step_rad_s': 2.0,
        'monitored_min_rad_s': 450.0, 'monitored_max_rad_s': 700.0,
        'output_dir': str(tmp_path / 'out'), 'zone_cache_dir': str(tmp_path / 'cache'),
        'hardware_id': 'test-gearbox', 'diagnostics_period_s': 0.5}}}
    path = tmp_path / 'monitor.yaml'
    path.write_text(yaml.safe_dump(p))
    return path


class LiveNode:
    def __init__(self, tmp_path, output_dir, domain_offset, extra=None, wait_for_input=True):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64
        pfile = params(tmp_path)
        p = yaml.safe_load(pfile.read_text())
        p['gear_modal_monitor']['ros__parameters'].update(
            {'output_dir': str(output_dir), 'max_mesh_frequency_rad_s': 2500.0,
             'max_accel_rad_s2': 500.0, **(extra or {})})
        pfile.write_text(yaml.safe_dump(p))
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   ROS_DOMAIN_ID=str((os.getpid() + domain_offset) % 90 + 5))
        os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
        self.env = env
        self.log = open(tmp_path / f'node{domain_offset}.log', 'w')
        self.hung_stacks = None
        self.proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'monitor',
                                      '--params', str(pfile)], cwd=ROOT, env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT)
        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node('gm_fault_driver')
        self.diags = []
        self.stamped = []           # (arrival time.monotonic(), msg)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      QoSProfile(depth=200,
                                                 reliability=ReliabilityPolicy.RELIABLE))
        self.pub = self.node.create_publisher(Float64, '/test/speed', qos_profile_sensor_data)
        self.Float64 = Float64
        # an executor of its own, stopped before the node is destroyed: rclpy.spin on a
        # destroyed node could spin hot holding the GIL (a CI run hung 20 min in close())
        from rclpy.executors import SingleThreadedExecutor
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._closing = threading.Event()
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()
        t0 = time.monotonic()
        while wait_for_input and self.pub.get_subscription_count() == 0:
            assert self.proc.poll() is None, open(self.log.name).read()
            assert time.monotonic() - t0 < 120
            time.sleep(0.1)
        time.sleep(0.3)

    def _spin(self):
        while not self._closing.is_set():
            self.executor.spin_once(timeout_sec=0.1)

    def _on_diag(self, msg):
        self.stamped.append((time.monotonic(), msg))
        self.diags.append(msg)

    def send(self, values, dt=0.02):
        for v in values:
            self.pub.publish(self.Float64(data=float(v)))
            time.sleep(dt)

    def status(self, suffix):
        for m in reversed(self.diags):
            for s in m.status:
                if s.name.endswith(suffix):
                    return s, {kv.key: kv.value for kv in s.values}
        return None, None

    def set_params(self, **kw):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        cli = self.node.create_client(SetParameters, '/gear_modal_monitor/set_parameters')
        assert cli.wait_for_service(timeout_sec=10)
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in kw.items()])
        fut = cli.call_async(req)
        t0 = time.monotonic()
        while not fut.done() and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        return fut.result().results

    def close(self):
        """End the node (SIGTERM; its stacks and SIGKILL if it hangs), then stop the driver's
        executor, destroy its node and shut rclpy down, in that order."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.hung_stacks = self._stacks_and_kill()
        self.stop_driver()
        self.log.close()

    def stop_driver(self):
        """Stop the driver's executor, then destroy its node and shut rclpy down."""
        self._closing.set()
        self._spinner.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def _stacks_and_kill(self):
        """A node that does not end on SIGTERM: its thread stacks (faulthandler on SIGUSR1),
        then SIGKILL. Returns the tail of its log for the failure message."""
        self.proc.send_signal(signal.SIGUSR1)
        time.sleep(2.0)
        self.proc.kill()
        self.proc.wait()
        self.log.flush()
        return open(self.log.name).read()[-6000:]
