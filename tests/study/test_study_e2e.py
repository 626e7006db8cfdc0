"""End to end through real processes: a short study (cabrig_study -> rig.sh -> node graph) and a
live switch. The report's numbers are checked against comfort_eval.evaluate on the same bags.
One seed keeps it short (n = 1: no interval); the statistics over seeds are tested on
synthetic bags in test_study_stats.py."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from comfort_eval.bag import BagReader
from comfort_eval.evaluate import evaluate_bag

STUDY = Path(sys.executable).parent / "cabrig_study"
DURATION = 2.0


def _table(md: str) -> list[dict]:
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    return [dict(zip(head, (c.strip() for c in ln.strip("|").split("|")), strict=True))
            for ln in lines[1:] if not ln.startswith("|---")]


def test_short_study_report_matches_the_bags(ros_domain, tmp_path):
    p = subprocess.run([str(STUDY), "--out", str(tmp_path), "--name", "short", "--roads", "less",
                        "--controllers", "skyhook_active_c20", "--duration", f"{DURATION:g}",
                        "--seed-list", "3"],
                       capture_output=True, text=True, timeout=280)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    study = tmp_path / "short"
    report = (study / "report" / "report.md").read_text()
    assert (study / "report" / "comfort_change.png").stat().st_size > 1000
    rows = {r["preset"]: r for r in _table(report.split("## Comfort")[1]) if "preset" in r}
    assert set(rows) == {"passive", "skyhook_active_c20"}
    for row in rows.values():  # one seed: the value, no interval
        assert row["n"] == "1" and "±" not in row["av [m/s²]"] + row["Δav sim [%]"]
    base = evaluate_bag(study / "less__passive__s3")
    ctrl = evaluate_bag(study / "less__skyhook_active_c20__s3", baseline_av=base["av"])
    assert abs(ctrl["duration_s"] - DURATION) < 0.05
    for rec, row in ((base, rows["passive"]), (ctrl, rows["skyhook_active_c20"])):
        assert float(row["av [m/s²]"]) == pytest.approx(rec["av"], abs=6e-5)
        assert float(row["F_max sim [kN]"]) == pytest.approx(rec["damper"]["max_force_n"] / 1e3,
                                                             abs=6e-3)
    assert float(rows["skyhook_active_c20"]["Δav sim [%]"]) == pytest.approx(
        ctrl["change_pct"], abs=0.06)
    assert rows["skyhook_active_c20"]["Δav thesis [%]"] == "-32.0"  # Table 5.1, less road
    results = json.loads((study / "report" / "results.json").read_text())
    findings = {f["key"]: f for f in results["findings"]}
    assert set(findings) >= {"active_gain", "long_dip_end_stops"}
    assert findings["active_gain"]["status"] == "inconclusive"  # n = 1: no interval
    assert results["comfort_table"][1]["seeds"] == [3]


def test_switch_at_the_right_sim_time(ros_domain, tmp_path):
    bag = tmp_path / "switch"
    p = subprocess.run([str(REPO / "scripts" / "rig.sh"), "--scenario", "less", "--controller",
                        "passive", "--controller", "skyhook_active_c20", "--switch",
                        "1.0:skyhook_active_c20", "--duration", "2", "--quiet", "--bag", str(bag)],
                       capture_output=True, text=True, timeout=280)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert (bag / "logs" / "plant.log").is_file()
    reader = BagReader(bag)
    active = [(t, m.data) for _, t, m in reader.messages(["/cab/controller/active"])]
    assert active[-1][1] == "skyhook_active_c20"
    assert [a for _, a in active][0] == "passive"
    selects = [m.data for _, _, m in reader.messages(["/cab/controller/select"])]
    assert any(s.startswith("skyhook_active_c20") for s in selects), selects  # request recorded
    # log time = the recorder's sim time on receipt, at most its 40-step lead behind the plant
    switched_at = active[-1][0] * 1e-9
    assert 1.0 - 0.01 <= switched_at <= 1.0 + 0.11
    cmds = {}
    topics = ["/cab/damper/command", "/cab/controllers/passive/command",
              "/cab/controllers/skyhook_active_c20/command"]
    for topic, _, m in reader.messages(topics):
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        cmds.setdefault(topic, {})[round(stamp, 4)] = list(m.effort)
    mux, pas, sky = (cmds[t] for t in topics)
    before = [t for t in mux if 0.1 < t < 0.95 and t in pas]
    after = [t for t in mux if 1.2 < t < 1.9 and t in sky]
    assert before and after
    assert all(mux[t] == pytest.approx(pas[t]) for t in before)
    assert all(mux[t] == pytest.approx(sky[t]) for t in after)
    # the swap itself is deterministic: the fade starts with the step stamped 1.0 s
    first_off = min(t for t in mux if t in pas and mux[t] != pytest.approx(pas[t]))
    assert first_off == pytest.approx(1.0)
