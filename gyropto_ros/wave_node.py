"""wave_node: skeleton (foundation). Replaced by the wave node issue."""

from rclpy.node import Node

from gyropto_ros.io.contract import NAMESPACE
from gyropto_ros.io.node_support import run_node


class WaveNode(Node):
    def __init__(self):
        super().__init__("wave_node", namespace=NAMESPACE)


def main(args=None):
    return run_node(WaveNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
