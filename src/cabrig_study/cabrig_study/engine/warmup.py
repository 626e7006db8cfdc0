"""Compile the offline twin's closed-loop kernel (engine.kernel) once and cache it, as
cab_plant.warmup does for the model's (scripts/env.sh runs both after installing):
`python -m cabrig_study.engine.warmup`."""

import time

from .batch import run_batch
from .case import Case


def main() -> None:
    t0 = time.monotonic()
    run_batch([Case("less", "skyhook_semi_c5", duration=0.01)])
    print(f"cabrig_study.engine kernels ready in {time.monotonic() - t0:.1f} s")


if __name__ == "__main__":
    main()
