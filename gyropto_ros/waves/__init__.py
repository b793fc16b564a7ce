"""Pure sea states (no rclpy): regular, harmonic components, JONSWAP/PM from a seed, measured records."""
