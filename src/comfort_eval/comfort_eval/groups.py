"""Groups of bags for `comfort_eval report --group NAME=GLOB`: one case on several road seeds.

A group is every bag directory its glob pattern(s) match. Its statistics (`comfort_eval.stats`):
av as mean with the 95 % Student-t interval over its bags, and the change of av against the
baseline:

* `--baseline-group B`, **paired by seed** when every bag of both groups names its seed (a
  directory name ending in `s<N>` or `seed<N>`, e.g. `less__passive__s3`, as cabrig_study
  writes them), the seeds are unique within each group and all of the group's seeds are in B:
  the mean of the per-seed changes against B's bag of the same seed, with their t-interval;
* otherwise **unpaired** (the reason is stated): 100 (mean av - mean av_B) / mean av_B with
  Welch's interval, the baseline mean taken as exact; every bag's own `change_pct` is then
  against B's mean av;
* `--baseline BAG` (one bag): the t-interval of the changes against that one bag's av.

No rclpy; the evaluation itself is `evaluate.evaluate_run`.
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass, field
from pathlib import Path

from .stats import mean_ci, paired_change, unpaired_change

SEED_IN_NAME = re.compile(r"(?:^|[_.-])s(?:eed)?[_-]?(\d+)$")
PAIRED_BY_SEED = "paired by seed"
SINGLE_BASELINE = "against one baseline bag"


def seed_of(bag) -> int | None:
    """The road seed a bag directory's name states (`..._s3`, `...-seed12`), else None."""
    m = SEED_IN_NAME.search(Path(str(bag).rstrip("/")).name)
    return int(m.group(1)) if m else None


@dataclass
class Group:
    name: str
    patterns: list[str]
    bags: list[str] = field(default_factory=list)
    records: list[dict] = field(default_factory=list)

    @property
    def seeds(self) -> list:
        return [seed_of(b) for b in self.bags]


def parse_group(text: str) -> Group:
    """'NAME=GLOB[,GLOB...]' -> Group with its matching bag directories (sorted); ValueError
    for a bad spec or a pattern that matches no directory."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ValueError(f"--group {text!r}: expected NAME=GLOB (quote the glob so the shell "
                         "does not expand it)")
    patterns = [p for p in spec.split(",") if p.strip()]
    bags = []
    for pattern in patterns:
        found = sorted(p for p in glob.glob(pattern) if Path(p).is_dir())
        if not found:
            raise ValueError(f"--group {name}: no bag directory matches {pattern!r}")
        bags += [b for b in found if b not in bags]
    return Group(name, patterns, bags)


def pairing(group: Group, base: Group) -> tuple[bool, str]:
    """(paired?, how): paired by seed when the bag names allow it, else why not."""
    seeds, base_seeds = group.seeds, base.seeds
    if None in seeds or None in base_seeds:
        missing = [b for b in group.bags + base.bags if seed_of(b) is None]
        return False, f"unpaired: no seed in the name of {missing[0]}"
    if len(set(seeds)) != len(seeds) or len(set(base_seeds)) != len(base_seeds):
        return False, "unpaired: a seed appears twice in a group"
    extra = sorted(set(seeds) - set(base_seeds))
    if extra:
        return False, f"unpaired: seed(s) {extra} not in baseline group {base.name}"
    return True, PAIRED_BY_SEED


def baseline_avs(group: Group, base: Group | None, baseline_av: float | None):
    """Per bag of `group`, the av its change is measured against (None: no baseline)."""
    if base is None:
        return [baseline_av] * len(group.bags)
    paired, _ = pairing(group, base)
    if paired:
        by_seed = {seed_of(b): r["av"] for b, r in zip(base.bags, base.records, strict=True)}
        return [by_seed[s] for s in group.seeds]
    return [mean_ci([r["av"] for r in base.records]).mean] * len(group.bags)


def summary(group: Group, base: Group | None = None, baseline: dict | None = None) -> dict:
    """The `groups[]` entry: bags, seeds, av and change of av as intervals (dicts), method."""
    avs = [r["av"] for r in group.records]
    out = {"name": group.name, "patterns": group.patterns, "bags": group.bags, "n": len(avs),
           "seeds": group.seeds, "av": mean_ci(avs, what=f"group {group.name}: av").as_dict(),
           "baseline": None, "pairing": None, "change_pct": None}
    what = f"group {group.name}: change of av"
    if base is not None:
        paired, how = pairing(group, base)
        base_av = [r["av"] for r in base.records]
        if paired:
            by_seed = dict(zip(base.seeds, base_av, strict=True))
            change = paired_change(avs, [by_seed[s] for s in group.seeds], what=what)
        else:
            change = unpaired_change(avs, base_av, what=what)
        out.update(baseline=base.name, pairing=how, change_pct=change.as_dict())
    elif baseline is not None:
        change = mean_ci([r["change_pct"] for r in group.records], what=what,
                         method=f"Student t of the changes {SINGLE_BASELINE}")
        out.update(baseline=baseline["bag"], pairing=SINGLE_BASELINE,
                   change_pct=change.as_dict())
    return out
