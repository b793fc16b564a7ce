"""Pure sea states (no rclpy): regular, harmonic components, JONSWAP/PM from a seed, measured records.

Conventions (η = r Σ a cos(ωt + φ), η̂ = a e^{−iφ}) are written once in ``waves/sea.py``; the synthesis
and resampling methods in ``docs/waves.md``.
"""

from gyropto_ros.waves.presets import DEFAULT_PRESET, load_sea_state, sea_from_entry, sea_state_names
from gyropto_ros.waves.record import MeasuredRecord, read_csv
from gyropto_ros.waves.sea import Sea, harmonics, regular
from gyropto_ros.waves.stream import Batch, SampleStream
from gyropto_ros.waves.spectra import (
    jonswap,
    jonswap_spectrum,
    pierson_moskowitz,
    pierson_moskowitz_spectrum,
    spectral_moment,
)

__all__ = [
    "Batch", "DEFAULT_PRESET", "MeasuredRecord", "SampleStream", "Sea", "harmonics", "jonswap", "jonswap_spectrum",
    "load_sea_state",
    "pierson_moskowitz", "pierson_moskowitz_spectrum", "read_csv", "regular", "sea_from_entry",
    "sea_state_names", "spectral_moment",
]
