"""`python -m cabrig_study.launch ...`: scripts/rig.sh's command line (see options.USAGE)."""

import signal
import sys
import threading

from .options import USAGE, HelpRequested, RigArgError, parse
from .run import GraphError, run_graph


def main(argv=None) -> int:
    try:
        spec = parse(sys.argv[1:] if argv is None else argv)
    except HelpRequested:
        print(USAGE, end="")
        return 0
    except RigArgError as exc:
        for line in str(exc).splitlines():
            print(f"rig.sh: error: {line}", file=sys.stderr)
        return 2
    interrupt = threading.Event()

    def on_signal(signum, frame):
        interrupt.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    try:
        return run_graph(spec, interrupt=interrupt).code
    except GraphError as exc:
        print(f"rig.sh: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
