"""Diagnostic levels, written once for the pure cores (no ROS import): the values of
diagnostic_msgs/DiagnosticStatus's OK, WARN, ERROR and STALE, as the cores' ``diagnostics()`` return them."""

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LOG = {OK: "info", WARN: "warning", ERROR: "error", STALE: "warning"}  # the log severity of each
