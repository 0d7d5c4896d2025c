"""Benchmark: how long a twin node executable takes from its start to its first message.

Each round starts `python -m dtwin_ros.nodes.twin.ROLE --ros-args --params-file
config/roam_air.yaml -p present:=ROLE,recorder` (the kernels already in numba's cache) and
times three things, wall clock:
  - `--help`: the Python imports and argument parsing;
  - seen: until this process sees the node in the ROS graph (discovery included);
  - step 0: until step 0 arrives here. The probe subscribes to the role's first output and
    stands in for the recorder. The controller and the vehicle have no step 0; for those the
    time is until the node is seen.
The median over the rounds is printed.

Run: .venv/bin/python benchmarks/bench_node_start.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

FIRST_OUTPUT = {'battery': '/battery/state', 'motor': '/motor/joint_state'}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--rounds', type=int, default=5)
    args = p.parse_args()
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from sensor_msgs.msg import BatteryState, JointState

    from dtwin_ros.nodes.contract import STREAM_QOS
    from dtwin_ros.nodes.twin.warmup import compile_kernels
    from dtwin_ros.params import DEFAULT_CONFIG
    from dtwin_ros.rosenv import apply_ros_env_defaults

    apply_ros_env_defaults()
    compile_kernels()
    rclpy.init()
    probe = Node('bench_probe')
    # the readers the recorder would have: the motor waits for both of its recorded outputs
    types = {'/battery/state': BatteryState, '/motor/joint_state': JointState,
             '/motor/dq_currents': Vector3Stamped}
    got: dict[str, float] = {}
    for topic, msg_type in types.items():
        probe.create_subscription(msg_type, topic,
                                  lambda _m, t=topic: got.setdefault(t, time.monotonic()),
                                  STREAM_QOS)
    print(f'{"role":<11} {"--help s":>9} {"seen s":>8} {"step 0 s":>9}')
    for role in ('battery', 'controller', 'motor', 'vehicle'):
        helps, seen, first = [], [], []
        for _ in range(args.rounds):
            start = time.monotonic()
            subprocess.run([sys.executable, '-m', f'dtwin_ros.nodes.twin.{role}', '--help'],
                           capture_output=True, check=True, timeout=60)
            helps.append(time.monotonic() - start)
            got.clear()
            start = time.monotonic()
            child = subprocess.Popen([sys.executable, '-m', f'dtwin_ros.nodes.twin.{role}',
                                      '--ros-args', '--params-file', str(DEFAULT_CONFIG),
                                      '-p', f'present:={role},recorder',
                                      '-p', 'startup_timeout_s:=60'],
                                     stderr=subprocess.DEVNULL)
            seen_s = None
            deadline = start + 60.0
            topic = FIRST_OUTPUT.get(role)
            while time.monotonic() < deadline:
                rclpy.spin_once(probe, timeout_sec=0.01)
                if seen_s is None and role in probe.get_node_names():
                    seen_s = time.monotonic() - start
                if seen_s is not None and (topic is None or topic in got):
                    break
            child.terminate()
            child.wait(timeout=30)
            seen.append(seen_s if seen_s is not None else float('nan'))
            first.append(got[topic] - start if topic in got else float('nan'))
        print(f'{role:<11} {statistics.median(helps):9.2f} {statistics.median(seen):8.2f} '
              f'{statistics.median(first):9.2f}')
    probe.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
