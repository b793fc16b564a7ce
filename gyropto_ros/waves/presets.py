"""Sea-state presets of ``config/sea_states.yaml`` (pure, no rclpy).

``load_sea_state(name, seed=None)`` builds the preset's ``Sea``; ``seed`` overrides the preset's seed
of a spectral sea (and is ignored by deterministic ones). Errors name the file, the preset and the key.
"""

from __future__ import annotations

import math
import os
from typing import Any, Mapping

from gyropto_ros.config import ConfigError, choice, config_path, load_yaml, number, section
from gyropto_ros.waves.sea import Sea, harmonics, regular
from gyropto_ros.waves.spectra import DEFAULT_BAND, DEFAULT_JITTER, DEFAULT_N_COMPONENTS, jonswap

SEA_STATES_FILE = "sea_states.yaml"
DEFAULT_PRESET = "jonswap_default"
KINDS = ("regular", "harmonics", "jonswap", "pierson_moskowitz")
MIN_PRESET_COMPONENTS = 200


def _presets(path) -> tuple[Mapping[str, Any], Mapping[str, Any], str]:
    p = config_path(path or SEA_STATES_FILE)
    data = load_yaml(p)
    source = str(p)
    presets = section(data, "sea_states", source)
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, Mapping):
        raise ConfigError(f"'defaults' in {source} must be a mapping")
    return presets, defaults, source


def sea_state_names(path: str | os.PathLike | None = None) -> list[str]:
    """The preset names of the file, in file order."""
    return list(_presets(path)[0])


def _omega(entry: Mapping[str, Any], where: str) -> float:
    if ("period" in entry) == ("omega" in entry):
        raise ConfigError(f"{where}: give exactly one of 'period' [s] or 'omega' [rad/s]")
    if "period" in entry:
        return 2.0 * math.pi / number(entry, "period", where, gt=0.0)
    return number(entry, "omega", where, gt=0.0)


def _band(entry, defaults, where) -> tuple[float, float]:
    band = entry.get("band", defaults.get("band", list(DEFAULT_BAND)))
    if not (isinstance(band, (list, tuple)) and len(band) == 2):
        raise ConfigError(f"band = {band!r} in {where}: must be [lo, hi] (× peak frequency)")
    lo = number({"band[0]": band[0]}, "band[0]", where, gt=0.0, lt=1.0)
    hi = number({"band[1]": band[1]}, "band[1]", where, gt=1.0)
    return lo, hi


def sea_from_entry(name: str, entry: Mapping[str, Any], seed: int | None = None,
                   defaults: Mapping[str, Any] | None = None, source: str = SEA_STATES_FILE) -> Sea:
    """Build a Sea from one preset mapping (the body of ``sea_states.<name>``)."""
    defaults = defaults or {}
    where = f"{source}, sea_states.{name}"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{where} must be a mapping, not {type(entry).__name__}")
    kind = choice(entry, "kind", KINDS, where)
    ramp = number(entry, "ramp_duration", where, ge=0.0, default=0.0)
    if kind == "regular":
        return regular(omega=_omega(entry, where), amplitude=number(entry, "amplitude", where, ge=0.0),
                       phase=number(entry, "phase", where, default=0.0), ramp_duration=ramp, name=name)
    if kind == "harmonics":
        components = entry.get("components")
        if not isinstance(components, list) or not components:
            raise ConfigError(f"components in {where}: must be a non-empty list of "
                              "{period | omega, amplitude, phase}")
        rows = []
        for i, c in enumerate(components):
            w = f"{where}.components[{i}]"
            if not isinstance(c, Mapping):
                raise ConfigError(f"{w} must be a mapping {{period | omega, amplitude, phase}}")
            rows.append((_omega(c, w), number(c, "amplitude", w, ge=0.0), number(c, "phase", w, default=0.0)))
        return harmonics(rows, ramp_duration=ramp, name=name)
    # spectral seas
    hs = number(entry, "hs", where, gt=0.0)
    tp = number(entry, "tp", where, gt=0.0)
    gamma = 1.0 if kind == "pierson_moskowitz" else number(entry, "gamma", where, ge=1.0, le=7.0)
    preset_seed = number(entry, "seed", where, ge=0, integer=True, default=0)
    n = number({**defaults, **entry}, "n_components", where, ge=MIN_PRESET_COMPONENTS, integer=True,
               default=DEFAULT_N_COMPONENTS)
    jitter = number({**defaults, **entry}, "jitter", where, ge=0.0, le=1.0, default=DEFAULT_JITTER)
    return jonswap(hs, tp, gamma, preset_seed if seed is None else seed, n_components=n,
                   band=_band(entry, defaults, where), jitter=jitter, ramp_duration=ramp, name=name, kind=kind)


def load_sea_state(name: str = DEFAULT_PRESET, seed: int | None = None,
                   path: str | os.PathLike | None = None) -> Sea:
    """The preset ``name`` of ``config/sea_states.yaml`` (or ``path``); ``seed`` overrides a spectral
    preset's seed. Unknown names raise ConfigError listing the known ones."""
    presets, defaults, source = _presets(path)
    if name not in presets:
        raise ConfigError(f"sea state {name!r} is not in {source}: known presets are {', '.join(presets)}")
    sea = sea_from_entry(name, presets[name], seed=seed, defaults=defaults, source=source)
    sea.info["preset"] = name
    sea.info["preset_file"] = source
    return sea
