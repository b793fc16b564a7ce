"""Pure control (no rclpy): slip estimator, semi-active c_c law, watchdog."""
