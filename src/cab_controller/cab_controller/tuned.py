"""The tuned presets (docs/controllers.md#tuning): family, semi-active, source, layers, and the
gains from the preset file `config/<name>.yaml` (the parameters file cabrig_tune writes for
the chosen trial, `cabrig_study.presetfile`; a controller node also loads it as it is with
--params-file).

Tuned with cabrig_tune on the training seeds 101-104 (`less`, `badly`), the realistic hardware
and sensors, the long dip and the 1 s lane change as constraint cases; the commands and the
study's choice in docs/controllers.md#tuning. The adaptive layer blends the smooth-road and
the rough-road (`rough_*`) gains by the roughness estimated from the chassis motion.
"""

from importlib.resources import files

import yaml

LAYERS = {"tuned_semi": ("lqg", True, ("adaptive", "roll", "stroke", "valve_lag"),
                         "the realistic semi_active hardware and sensors"),
          "tuned_active": ("lqg", False, ("adaptive", "roll", "stroke"),
                           "the realistic active hardware and sensors")}


def preset_file_gains(name: str) -> dict:
    """Every gain of the preset file config/<name>.yaml (NODE: ros__parameters: {preset, ...})."""
    doc = yaml.safe_load(files(__package__).joinpath("config", f"{name}.yaml").read_text())
    params = dict(doc[name]["ros__parameters"])
    if params.pop("preset", None) != name:
        raise ValueError(f"config/{name}.yaml is not the preset file of {name}")
    return params


TUNED = {name: (family, semi, preset_file_gains(name),
                f"tuned with cabrig_tune for {what} (config/{name}.yaml)", layers)
         for name, (family, semi, layers, what) in LAYERS.items()}
