"""A minimal stand-in for a real BMS: a constant-voltage pack in its own process, written with
plain rclpy messages only (no dtwin_ros imports), answering each /controller/dc_bus stamp.

    python constant_pack.py --voltage-v 72 --n-steps 3000 --subscribers 3
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState


def main() -> int:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    p = argparse.ArgumentParser()
    p.add_argument('--voltage-v', type=float, default=72.0)
    p.add_argument('--soc', type=float, default=0.7)
    p.add_argument('--n-steps', type=int, required=True)
    p.add_argument('--step-ns', type=int, default=1_000_000)
    p.add_argument('--subscribers', type=int, default=3)
    p.add_argument('--max-wall-s', type=float, default=60.0)
    args = p.parse_args()
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    done = []
    try:
        with rclpy.init():
            node = Node('constant_pack')
            pub = node.create_publisher(BatteryState, '/battery/state', qos)

            def answer(stamp, current: float) -> None:
                msg = BatteryState()
                msg.header.stamp = stamp
                msg.voltage = args.voltage_v
                msg.current = current  # ROS sign, as the controller drew it
                msg.percentage = args.soc
                msg.present = True
                pub.publish(msg)

            def on_bus(msg: BatteryState) -> None:
                answer(msg.header.stamp, msg.current)
                stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                if stamp_ns >= args.n_steps * args.step_ns:
                    done.append(True)

            node.create_subscription(BatteryState, '/controller/dc_bus', on_bus, qos)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            deadline = time.monotonic() + args.max_wall_s
            while pub.get_subscription_count() < args.subscribers:
                executor.spin_once(timeout_sec=0.05)
                if time.monotonic() > deadline:
                    return 4
            answer(BatteryState().header.stamp, 0.0)  # step 0
            while not done and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            pub.wait_for_all_acked()
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    return 0 if done else 5


if __name__ == '__main__':
    sys.exit(main())
