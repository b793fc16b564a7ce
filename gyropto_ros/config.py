"""Finding and validating the YAML files of ``config/``.

One source of truth per parameter: the YAML in ``config/``. Each pure module turns its part of a file into
a frozen dataclass that validates itself with the helpers below, so every error names the file, the key,
the value and what would be right, e.g.
``coupling_cc_max = -1.0 in config/controller.yaml: must be > coupling_cc_min (0.0)``.

Where the files are: ``$GYROPTO_CONFIG_DIR`` if set; else the source tree's ``config/`` when the package
runs from a checkout; else the installed ``share/gyropto_ros/config`` found through the ament index.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping

import yaml

PACKAGE = "gyropto_ros"


class ConfigError(ValueError):
    """A configuration value is missing, malformed or out of range."""


def config_dir() -> Path:
    env = os.environ.get("GYROPTO_CONFIG_DIR")
    if env:
        return Path(env)
    source = Path(__file__).resolve().parent.parent / "config"
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / "config"
    except Exception as exc:  # PackageNotFoundError, or ament_index_python missing
        raise ConfigError(
            f"cannot find the {PACKAGE} config folder: not in a source tree, not in the ament index "
            f"({exc}); set GYROPTO_CONFIG_DIR"
        ) from exc


def config_path(name: str | os.PathLike) -> Path:
    """``name`` as given if it is a path that exists, else ``config_dir() / name``."""
    p = Path(name)
    if p.exists():
        return p
    return config_dir() / p


def load_yaml(path: str | os.PathLike) -> dict:
    p = config_path(path)
    try:
        with open(p, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except FileNotFoundError as exc:
        raise ConfigError(f"config file {p} does not exist") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {p} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"config file {p} must hold a mapping at its top level, not {type(data).__name__}")
    return data


def _where(source: str | None) -> str:
    return f" in {source}" if source else ""


def section(data: Mapping[str, Any], key: str, source: str | None = None) -> Mapping[str, Any]:
    if key not in data:
        raise ConfigError(f"section '{key}' missing{_where(source)}")
    value = data[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f"'{key}'{_where(source)} must be a mapping, not {type(value).__name__}")
    return value


def number(
    data: Mapping[str, Any],
    key: str,
    source: str | None = None,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    default: float | None = None,
    integer: bool = False,
) -> float:
    """A finite number ``data[key]`` within the given bounds; errors name the key, value and range."""
    if key not in data or data[key] is None:
        if default is not None:
            return default
        raise ConfigError(f"'{key}' missing{_where(source)}")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} = {value!r}{_where(source)}: must be a number")
    if integer and float(value) != int(value):
        raise ConfigError(f"{key} = {value!r}{_where(source)}: must be a whole number")
    value = int(value) if integer else float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value}{_where(source)}: must be finite")
    check_range(key, value, source, gt=gt, ge=ge, lt=lt, le=le)
    return value


def check_range(
    key: str,
    value: float,
    source: str | None = None,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> None:
    for bound, ok, word in (
        (gt, lambda v, b: v > b, ">"),
        (ge, lambda v, b: v >= b, ">="),
        (lt, lambda v, b: v < b, "<"),
        (le, lambda v, b: v <= b, "<="),
    ):
        if bound is not None and not ok(value, bound):
            raise ConfigError(f"{key} = {value}{_where(source)}: must be {word} {bound}")


def choice(data: Mapping[str, Any], key: str, options: tuple[str, ...], source: str | None = None,
           default: str | None = None) -> str:
    value = data.get(key, default)
    if value is None:
        raise ConfigError(f"'{key}' missing{_where(source)}")
    if value not in options:
        raise ConfigError(f"{key} = {value!r}{_where(source)}: must be one of {', '.join(options)}")
    return value


def ros_parameters(path: str | os.PathLike, node: str) -> dict[str, Any]:
    """The ``/**/<node>: ros__parameters`` mapping of a ROS parameter file (``config/`` or a path): a node's
    defaults, as ``ros2 run`` without a params file gets them."""
    p = config_path(path)
    data = load_yaml(p)
    params = section(section(data, f"/**/{node}", str(p)), "ros__parameters", str(p))
    return dict(params)
