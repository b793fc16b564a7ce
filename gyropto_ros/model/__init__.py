"""Pure model of the GyroPTO device (no rclpy): parameters, dynamics, hydrodynamics, integrators."""
