"""Many truck variants stepped together (parameter sweeps, Monte-Carlo, controller tuning).

The same model as TruckModel (cab_plant.core), vectorised over a leading variant axis:

    batch = TruckBatch.variants(load_vehicle(), {"cab.c_f": np.linspace(1e3, 8e3, 256)})
    for k in range(steps):
        batch.step(commands, road[k], road[k + 1])     # (N, 4) N; (9,) or (N, 9) each
        a_z = batch.outputs()["imu"]["b_pillar"][0][:, 2]

A road vector is [z_post fl fr rl rr (m), zdot_post (m/s), steering-wheel angle (rad)].
"""

import numpy as np

from cab_plant.core import DT, Core, channels
from cab_plant.hardware import check_kind
from cab_plant.params import truck_params


class TruckBatch:
    """N variants: `vehicles` is a list of flat vehicle dicts (cabrig_common.vehicle), one per
    variant. Hardware kinds, speed and configuration (rig, driving) are common to all."""

    def __init__(self, vehicles: list[dict], hardware_front: str = "passive",
                 hardware_rear: str | None = None, *, speed: float = 70 / 3.6,
                 substeps: int = 1, stop_substeps: int = 8, configuration: str = "rig"):
        if not isinstance(vehicles, (list, tuple)) or not vehicles:
            raise ValueError("vehicles must be a non-empty list of flat vehicle dicts")
        hardware_rear = hardware_front if hardware_rear is None else hardware_rear
        check_kind(hardware_front, "front")
        check_kind(hardware_rear, "rear")
        params = []
        for i, v in enumerate(vehicles):
            try:
                params.append(truck_params(v, configuration))
            except ValueError as exc:
                raise ValueError(f"variant {i}: {exc}") from exc
        shared = all(v == vehicles[0] for v in vehicles[1:])
        self._core = Core(params, hardware_front, hardware_rear, speed, substeps, stop_substeps,
                          shared=shared)
        self.n = len(params)
        self.dt = DT
        self.params = params

    @classmethod
    def variants(cls, vehicle: dict, overrides: dict, **kwargs) -> "TruckBatch":
        """Variants of one vehicle: overrides maps keys to equal-length sequences of values."""
        lengths = {len(np.atleast_1d(v)) for v in overrides.values()}
        if len(lengths) != 1:
            raise ValueError(f"override sequences must have one common length, got {lengths}")
        n = lengths.pop()
        for key in overrides:
            if key not in vehicle:
                raise ValueError(f"override of unknown vehicle key {key!r}")
        vehicles = [{**vehicle, **{k: float(np.atleast_1d(v)[i]) for k, v in overrides.items()}}
                    for i in range(n)]
        return cls(vehicles, **kwargs)

    @property
    def t(self) -> float:
        return self._core.t

    @property
    def state(self) -> np.ndarray:
        """(N, 33) states (layout in cab_plant.kinematics and linear), a copy."""
        return self._core.x.copy()

    def reset(self) -> None:
        self._core.reset()

    def _road(self, road) -> np.ndarray:
        u = np.asarray(road, dtype=float)
        if u.shape not in ((9,), (self.n, 9)):
            raise ValueError(f"road must have shape (9,) or ({self.n}, 9), got {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("road contains non-finite values")
        # a fresh C-contiguous array: the kernels see one call signature whatever the input
        return np.array(np.broadcast_to(u, (self.n, 9)), order="C")

    def step(self, command, road0, road1, failsafe: bool = False) -> None:
        """t -> t + dt for every variant: command (4,) or (N, 4) N held; roads at t, t + dt."""
        cmd = np.asarray(command, dtype=float)
        if cmd.shape not in ((4,), (self.n, 4)):
            raise ValueError(f"command must have shape (4,) or ({self.n}, 4), got {cmd.shape}")
        if not np.isfinite(cmd).all():
            raise ValueError("command contains non-finite forces")
        self._core.step(np.array(np.broadcast_to(cmd, (self.n, 4)), order="C"), self._road(road0),
                        self._road(road1), bool(failsafe))

    def outputs(self) -> dict:
        """Sensor arrays at t by name (cab_plant.core.channels), leading axis = variant."""
        return channels(self._core.outputs())
