"""What `repair` recovered and lost, in words (`str(report)`) and numbers."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

STATE_TOPIC = "/cab/suspension/state"
STEP_NS = 2_500_000  # the plant step (cabrig_common.names.DT_NS)


@dataclass
class RepairReport:
    """What `repair` recovered and lost."""

    path: Path
    chunks_recovered: int = 0
    counts: dict = field(default_factory=dict)  # topic -> messages recovered
    start_ns: int | None = None
    end_ns: int | None = None  # last recovered log time
    lost_bytes: int = 0  # bytes of the damaged tail dropped
    lost_span_ns: tuple | None = None  # (start, end) log times of a partial chunk, if known
    problem: str = ""  # what was wrong ('' if the MCAP was intact)
    rebuilt: bool = False  # the MCAP file was rewritten
    topic_end_ns: dict = field(default_factory=dict)  # topic -> last recovered log time
    acknowledged_ns: int | None = None  # the recorder's last acknowledged progress
    plant_steps: int | None = None  # the plant's step count, from its last diagnostics

    @property
    def state_end_ns(self) -> int | None:
        return self.topic_end_ns.get(STATE_TOPIC)

    @property
    def lost_steps(self) -> int:
        """Steps the recorder acknowledged (or the plant reported) that were not recovered."""
        end = self.state_end_ns
        have = -1 if end is None else end // STEP_NS
        want = max(-1 if self.acknowledged_ns is None else self.acknowledged_ns // STEP_NS,
                   -1 if self.plant_steps is None else self.plant_steps)
        return max(0, want - have)

    @property
    def messages_recovered(self) -> int:
        return sum(self.counts.values())

    def __str__(self) -> str:
        lines = [f"{self.path}: {self.problem or 'MCAP intact'}"]
        span = ""
        if self.start_ns is not None:
            span = f", log time {self.start_ns * 1e-9:.3f} .. {self.end_ns * 1e-9:.3f} s"
        lines.append(
            f"  recovered {self.messages_recovered} messages in "
            f"{self.chunks_recovered} chunks{span}"
        )
        for topic, n in sorted(self.counts.items()):
            lines.append(f"    {topic}: {n}")
        if self.lost_bytes:
            lost = f"  lost {self.lost_bytes} bytes of damaged tail"
            if self.lost_span_ns:
                a, b = self.lost_span_ns
                lost += f" (a partial chunk of log time {a * 1e-9:.3f} .. {b * 1e-9:.3f} s)"
            lines.append(lost)
        end = self.state_end_ns
        have = "no state" if end is None else f"states to t = {end * 1e-9:.4f} s"
        if self.acknowledged_ns is not None:
            lines.append(f"  the recorder acknowledged t = {self.acknowledged_ns * 1e-9:.4f} s;"
                         f" recovered {have}")
        if self.plant_steps is not None:
            lines.append(f"  the plant reported {self.plant_steps} steps in its diagnostics")
        if self.lost_steps:
            lines.append(f"  lost {self.lost_steps} steps ({self.lost_steps * STEP_NS * 1e-9:.4f}"
                         " s) of acknowledged data")
        elif not self.lost_bytes:
            lines.append("  nothing lost" if self.acknowledged_ns is not None else
                         "  nothing lost on disk (no recorder progress file to compare with)")
        return "\n".join(lines)
