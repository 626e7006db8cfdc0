"""`cabrig_study --engine offline` against the node graph: the same small plan through both
engines gives the same results.json (every number to 1e-9; the run's wall time apart)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_engine_equivalence import assert_same_record

STUDY = Path(sys.executable).parent / "cabrig_study"
PLAN = ["--roads", "less", "--controllers", "skyhook_semi_c5", "--duration", "2",
        "--seed-list", "4"]


def _study(tmp_path, engine: str) -> dict:
    p = subprocess.run([str(STUDY), "--out", str(tmp_path), "--name", engine, "--engine",
                        engine, *PLAN], capture_output=True, text=True, timeout=400)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    out = json.loads((tmp_path / engine / "report" / "results.json").read_text())
    for r in out["runs"]:
        r.pop("wall_s")
        r["bag"] = Path(r["bag"]).name
    return out


@pytest.mark.graph
def test_offline_study_is_the_graph_study(ros_domain, tmp_path):
    graph = _study(tmp_path, "graph")
    offline = _study(tmp_path, "offline")
    assert [r["run"] for r in offline["runs"]] == ["less__passive__s4",
                                                   "less__skyhook_semi_c5__s4"]
    for key in ("runs", "comfort_table", "findings"):
        assert_same_record(offline[key], graph[key], key)
    assert not (tmp_path / "offline" / "less__passive__s4").exists()  # no bags


def test_offline_refuses_graph_only_options(tmp_path):
    p = subprocess.run([str(STUDY), "--out", str(tmp_path), "--engine", "offline",
                        "--report-only", *PLAN], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "offline engine records none" in p.stderr
