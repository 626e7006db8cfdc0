"""The recorder's acknowledged progress beside its bag (`DIR/recorder_progress`), for repair."""

import os
from pathlib import Path

PROGRESS_FILE = "recorder_progress"  # the recorder's newest acknowledged progress (ns, text)
PROGRESS_WIDTH = 21  # bytes: 20 digits and a newline, rewritten in place


class ProgressFile:
    """The recorder's acknowledged progress beside the bag: one number, rewritten in place
    (pwrite, no fsync: it survives the recorder's SIGKILL, not a power loss)."""

    def __init__(self, bag_dir):
        self._fd = os.open(Path(bag_dir) / PROGRESS_FILE, os.O_WRONLY | os.O_CREAT, 0o644)

    def write(self, progress_ns: int) -> None:
        os.pwrite(self._fd, b"%020d\n" % progress_ns, 0)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_progress(bag_dir) -> int | None:
    """The acknowledged progress (ns) a recorder left in `bag_dir`, or None."""
    try:
        text = (Path(bag_dir) / PROGRESS_FILE).read_bytes()[:PROGRESS_WIDTH]
        return int(text)
    except (OSError, ValueError):
        return None
