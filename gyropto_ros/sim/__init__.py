"""The simulator's logic without ROS (no rclpy): its parameters (``config``), the η stream that feeds the
excitation (``elevation``) and the core the node steps (``core``). docs/simulator.md."""

from gyropto_ros.sim.config import NODE_KEY, SimConfig, load_sim_config, parameter_defaults
from gyropto_ros.sim.core import CouplingLimiter, SimCore, SimSample, build_core
from gyropto_ros.sim.elevation import WaveStream

__all__ = ["CouplingLimiter", "NODE_KEY", "SimConfig", "SimCore", "SimSample", "WaveStream", "build_core",
           "load_sim_config", "parameter_defaults"]
