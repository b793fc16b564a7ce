"""sim_node: skeleton (foundation). Replaced by the sim node issue."""

from rclpy.node import Node

from gyropto_ros.io.contract import NAMESPACE
from gyropto_ros.io.node_support import run_node


class SimNode(Node):
    def __init__(self):
        super().__init__("sim_node", namespace=NAMESPACE)


def main(args=None):
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
