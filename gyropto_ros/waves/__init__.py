"""Pure sea states (no rclpy): regular, harmonic components, JONSWAP/PM from a seed, measured records.

Conventions (η = r Σ a cos(ωt + φ), η̂ = a e^{−iφ}) are written once in ``waves/sea.py``.
"""

from gyropto_ros.waves.sea import Sea, harmonics, regular

__all__ = ["Sea", "harmonics", "regular"]
