"""The one vehicle description shared by all nodes (a ROS 2 parameters YAML).

The packaged file `config/vehicle.yaml` gives every value with its unit and source. Nodes pass
it (or a user's copy) with `--params-file`; offline code reads it with `load_vehicle()`.
Keys are flat and dotted as ROS sees them, e.g. `cab.l_f`.
"""

import copy
import functools
from importlib import resources
from pathlib import Path

import yaml


def default_vehicle_path() -> Path:
    return Path(str(resources.files("cabrig_common") / "config" / "vehicle.yaml"))


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


@functools.lru_cache(maxsize=8)
def _parse(text: str):
    """The YAML document of `text`, parsed once (a sweep checks thousands of cases)."""
    return yaml.safe_load(text)


def load_vehicle(path: str | Path | None = None) -> dict:
    """Flat {dotted name: value} of a vehicle parameters file (`/**: ros__parameters:`)."""
    path = Path(path) if path else default_vehicle_path()
    try:
        doc = copy.deepcopy(_parse(path.read_text()))
        params = doc["/**"]["ros__parameters"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a cabrig vehicle parameters file ({exc})") from exc
    return _flatten(params)


def declare_vehicle(node, prefixes: tuple[str, ...]) -> dict:
    """Declare the vehicle parameters under `prefixes` on `node` (defaults from the packaged
    file, overridden by --params-file) and return their values, flat. A value of another type
    than the packaged one (an int for a float is fine) or beyond params.bounded raises
    ConfigError naming every such key."""
    from rcl_interfaces.msg import ParameterDescriptor

    from .params import ConfigError, bounded

    defaults = {k: v for k, v in load_vehicle().items() if k.startswith(prefixes)}
    out, problems = {}, []
    for k, v in defaults.items():
        got = node.declare_parameter(k, v, ParameterDescriptor(dynamic_typing=True)).value
        if isinstance(v, float) and isinstance(got, int) and not isinstance(got, bool):
            got = float(got)
        err = (f"must be of type {type(v).__name__}, got {got!r}"[:200]
               if type(got) is not type(v) else bounded(got))
        if err:
            problems.append(f"{k}: {err}")
        out[k] = got
    if problems:
        raise ConfigError("invalid vehicle parameters:\n  " + "\n  ".join(problems))
    return out
