"""Builds the laws beyond the thesis and the layers of a preset (make_law calls it).

Hardware facts a law needs come from the vehicle description: the valve (hardware.semi_active.*)
and the damping present whatever the command, the residual cab.c_res_* and, on the active
hardware, the actuator's own hardware.active.c_parallel (the LQG design model's c0).
"""

import numpy as np

from .geometry import CabGeometry
from .laws import Law
from .presets import GAINS, LAYER_GAINS, Preset
from .valve import Valve


def c0(vehicle: dict, semi_active: bool) -> np.ndarray:
    """(4,) N s/m, the damping at each corner whatever the command (LQG design model)."""
    keys = ["cab.c_res_front", "cab.c_res_rear"] + ([] if semi_active
                                                    else ["hardware.active.c_parallel"])
    missing = [k for k in keys if k not in vehicle]
    if missing:
        raise ValueError(f"vehicle description lacks {', '.join(missing)}")
    par = 0.0 if semi_active else float(vehicle["hardware.active.c_parallel"])
    f, r = float(vehicle["cab.c_res_front"]) + par, float(vehicle["cab.c_res_rear"]) + par
    return np.array([f, f, r, r])


def base_law(family: str, semi_active: bool, gains: dict, vehicle: dict) -> Law:
    """A law of the families lqg, sh_add, hybrid."""
    from .lqg import LqgLaw
    from .semi_laws import HybridLaw, ShAddLaw

    valve = Valve.from_vehicle(vehicle)
    if family == "lqg":
        if semi_active:
            gains = {k: v for k, v in gains.items() if k != "f_limit"}
        return LqgLaw(CabGeometry.from_vehicle(vehicle), semi_active, c0(vehicle, semi_active),
                      valve, **gains)
    if family == "sh_add":
        return ShAddLaw(valve, **gains)
    if family == "hybrid":
        return HybridLaw(valve, **gains)
    raise ValueError(f"no law of family {family!r} here")


def layered(preset: Preset, vehicle: dict, make_base) -> Law:
    """The preset's law, wrapped in its layers; make_base(gains) builds the bare law."""
    from .adaptive import AdaptiveLayer
    from .layers import StrokeLayer, ValveLagLayer
    from .roll import RollLayer

    gains = dict(preset.gains)
    own = set(GAINS[preset.family])
    law = make_base({k: v for k, v in gains.items() if k in own})
    for layer in preset.layers:
        mine = {k: gains[k] for k in LAYER_GAINS[layer] if k in gains}
        if layer == "adaptive":
            rough = {k[6:]: v for k, v in gains.items() if k.startswith("rough_")}
            law = AdaptiveLayer(law, make_base({**{k: gains[k] for k in law.gains}, **rough}),
                                mine)
        elif layer == "stroke":
            law = StrokeLayer(law, mine)
        elif layer == "roll":
            law = RollLayer(law, CabGeometry.from_vehicle(vehicle), Valve.from_vehicle(vehicle),
                            mine)
        elif layer == "valve_lag":
            g = CabGeometry.from_vehicle(vehicle)
            law = ValveLagLayer(law, Valve.from_vehicle(vehicle), [g.c_f, g.c_f, g.c_r, g.c_r],
                                mine)
        else:
            raise ValueError(f"unknown layer {layer!r}; valid: {', '.join(LAYER_GAINS)}")
    return law
