"""Pure controller core (no rclpy): slip estimator (Kalman filter), semi-active c_c law, watchdog and stamp
judgement, encoder plausibility.

``Controller(config).on_measurement(stamp, positions, cc_applied, arrival) -> ControllerOutput``; the
controller node and the batch evaluation both call it. See docs/control.md.
"""

from gyropto_ros.control.config import ControllerConfig, load_controller_config
from gyropto_ros.control.controller import Controller, ControllerOutput
from gyropto_ros.control.estimator import Estimate, SlipEstimator

__all__ = ["Controller", "ControllerConfig", "ControllerOutput", "Estimate", "SlipEstimator",
           "load_controller_config"]
