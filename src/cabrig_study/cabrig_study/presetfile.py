"""A preset's gains as the ROS parameters YAML its controller node loads with --params-file.

    skyhook_semi_c5:            # the node: named after its preset (cab_controller.nodes)
      ros__parameters:
        preset: skyhook_semi_c5
        c_sky: 3512.0
        v0: 0.01

The node takes the file as it is: `skyhook_controller --ros-args -p preset:=skyhook_semi_c5
--params-file FILE`, or through the graph `scripts/rig.sh --controller skyhook_semi_c5
--params-file FILE ...` (rig.sh passes the file to every node; only that controller node reads
this section). The preset on the command line must be the file's (the node checks it).
"""

from pathlib import Path

import yaml

from cab_controller.laws import make_law


def preset_params(preset: str, gains: dict, vehicle: dict | None = None) -> dict:
    """{node: {"ros__parameters": {...}}} with every gain of the law (the preset's, overridden
    by `gains`); ValueError from the law's validators."""
    law = make_law(preset, vehicle, **gains)
    return {preset: {"ros__parameters": {"preset": preset, **law.gains}}}


def write_preset_file(path: str | Path, preset: str, gains: dict, comment: str = "") -> Path:
    path = Path(path)
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(head + yaml.safe_dump(preset_params(preset, gains), sort_keys=False))
    return path


def read_preset_file(path: str | Path) -> tuple[str, dict]:
    """(preset, gains) of a file written by write_preset_file; ValueError on another layout."""
    doc = yaml.safe_load(Path(path).read_text())
    try:
        (node, body), = doc.items()
        params = dict(body["ros__parameters"])
        preset = params.pop("preset")
    except (AttributeError, KeyError, TypeError, ValueError):
        raise ValueError(f"{path}: not a preset parameters file (NODE: ros__parameters: "
                         "{preset: ..., gains})") from None
    make_law(preset, None, **params)
    return preset, params
