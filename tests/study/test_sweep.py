"""cabrig_sweep: the grid's expansion, bad input refused before a run, and resumption that runs
nothing finished again (a partial store, a real SIGINT)."""

import json
import signal
import subprocess

import numpy as np
import pytest
from conftest import BIN, wait_for

from cabrig_study import sweep
from cabrig_study.grid import GridError, make_grid, parse_values
from cabrig_study.runstore import RunStore

TINY = ["--preset", "skyhook_semi_c5", "--road", "less", "--seeds", "1", "--duration", "0.5",
        "--workers", "1", "--no-progress"]


def test_grid_expands_to_the_product_with_passive_on_the_same_seeds():
    g = make_grid({"presets": ["skyhook_semi_c5", "skyhook_active_c20"],
                   "gains": {"c_sky": "1000:3000:3"}, "roads": ["less", "badly"], "seeds": 2,
                   "first_seed": 5, "speeds": [15.0, 20.0], "hardware": [None, "active_ideal"]})
    pts = g.points()
    assert len(pts) == 2 * 3 * 2 * 2 * 2
    assert sorted({dict(p.gains)["c_sky"] for p in pts}) == [1000.0, 2000.0, 3000.0]
    p = pts[-1]
    assert (p.preset, p.road, p.speed, p.hardware) == ("skyhook_active_c20", "badly", 20.0,
                                                        ("active_ideal", "active_ideal"))
    cases, base = g.cases(p), g.baseline(p)
    assert [c.seed for c in cases] == [b.seed for b in base] == [5, 6]
    assert {(c.preset, c.gains["c_sky"], c.speed) for c in cases} == {("skyhook_active_c20",
                                                                       3000.0, 20.0)}
    assert {(b.preset, len(b.gains), b.speed, b.scenario) for b in base} == {
        ("passive", 0, 20.0, "badly")}
    assert parse_values("10:1000:3:log") == pytest.approx((10.0, 100.0, 1000.0))
    assert parse_values("1,2.5") == (1.0, 2.5)
    np.testing.assert_allclose(parse_values("1000:20000:8"), np.linspace(1000, 20000, 8))


@pytest.mark.parametrize("args, message", [
    (["--preset", "nope", "--road", "less"], "unknown preset 'nope'"),
    (["--preset", "skyhook_semi_c5", "--gain", "q_scale=1:2:2", "--road", "less"],
     "unknown gain 'q_scale'"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=-100:2000:3", "--road", "less"],
     "c_sky must be >= 0"),
    (["--preset", "skyhook_semi_c5", "--gain", "c_sky=1:2:0", "--road", "less"],
     "expected LO:HI:N"),
    (["--preset", "skyhook_semi_c5", "--road", "lesss"], "unknown scenario 'lesss'"),
    (["--preset", "skyhook_semi_c5"], "no roads: the grid has no cases"),
    (["--road", "less"], "no presets: the grid has no cases"),
    (["--preset", "skyhook_semi_c5", "--road", "less", "--hardware", "magic"],
     "hardware 'magic'"),
])
def test_bad_grid_refused_before_anything_runs(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert sweep.main([*args, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_yaml_grid_with_unknown_key_is_refused(tmp_path):
    spec = tmp_path / "grid.yaml"
    spec.write_text("presets: [skyhook_semi_c5]\nroads: [less]\ngain: {c_sky: 1000}\n")
    with pytest.raises(GridError, match="unknown key.*gain"):
        sweep.spec_of(sweep.parser().parse_args(["--grid", str(spec), "--out", "x"]))


def test_resume_from_a_partial_store_runs_only_what_is_missing(tmp_path):
    out = tmp_path / "s"
    # the first time on two processes (runs stored as they finish), the resumption in process
    assert sweep.main([*TINY, "--gain", "c_sky=1000,4000", "--out", str(out),
                       "--workers", "2"]) == 0
    store = out / "runs.jsonl"
    full = store.read_text().splitlines(keepends=True)
    assert len(full) == 3  # two gains and passive, one seed
    first = (out / "results.csv").read_text()
    # an interruption: two runs finished, the third cut short while it was written
    store.write_text("".join(full[:2]) + full[2][:40])
    assert RunStore(store).torn == 1
    assert sweep.main([*TINY, "--gain", "c_sky=1000,4000", "--out", str(out)]) == 0
    lines = store.read_text().splitlines(keepends=True)
    assert lines[:2] == full[:2]                      # finished runs kept as they were
    recs = _records_ok(store)
    assert sorted(r["key"] for r in recs) == sorted(json.loads(x)["key"] for x in full)
    assert (out / "results.csv").read_text() == first  # the re-run one is the same run
    for name in ("results.json", "runs.csv", "pareto.png",
                 "delta_av_skyhook_semi_c5_c_sky.png"):
        assert (out / name).stat().st_size > 0


def _records_ok(path):
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return out


def test_sigint_mid_sweep_keeps_finished_runs_and_the_restart_skips_them(tmp_path):
    out = tmp_path / "s"
    cmd = [str(BIN / "cabrig_sweep"), *TINY, "--gain", "c_sky=500:4000:5", "--out", str(out)]
    store = out / "runs.jsonl"
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: store.exists() and len(_records_ok(store)) >= 2, 300, 0.05)
        p.send_signal(signal.SIGINT)
        err = p.communicate(timeout=120)[1]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert "finished runs are kept" in err
    kept = {r["key"] for r in _records_ok(store)}
    assert 2 <= len(kept) < 6
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{len(kept)} runs already in" in r.stderr
    keys = [rec["key"] for rec in _records_ok(store)]
    assert len(keys) == len(set(keys)) == 6 and kept <= set(keys)
