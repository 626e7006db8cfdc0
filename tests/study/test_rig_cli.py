"""scripts/rig.sh and cabrig_study: --help, and invalid options refused before anything starts."""

import subprocess

from conftest import REPO

RIG = REPO / "scripts" / "rig.sh"


def rig(*args, timeout=120):
    return subprocess.run([str(RIG), *args], capture_output=True, text=True, timeout=timeout)


def test_help_documents_every_option():
    p = rig("--help")
    assert p.returncode == 0
    for opt in ("--scenario", "--controller", "--select", "--switch", "--duration", "--seed",
                "--realtime", "--bag", "--hardware", "--speed", "--fallback", "--step-timeout"):
        assert opt in p.stdout


def test_shell_level_errors(tmp_path):
    for args, message in ((["--bogus"], "unknown option '--bogus'"),
                          (["--scenario"], "--scenario needs a value"),
                          (["--timeout", "soon"], "--timeout must be a positive number")):
        p = rig(*args, "--bag", str(tmp_path / "b"))
        assert p.returncode == 2 and f"rig.sh: error: {message}" in p.stderr, p.stderr
    assert list(tmp_path.iterdir()) == []


def test_every_problem_listed_before_anything_starts(tmp_path):
    p = rig("--scenario", "nope", "--controller", "skyhook_c7", "--controller", "passive",
            "--switch", "5", "--switch", "x:passive", "--switch", "2:lqr_q10",
            "--duration", "-1", "--hardware", "magic", "--bag", str(tmp_path))
    assert p.returncode == 2
    for message in ("unknown scenario 'nope'", "unknown controller preset 'skyhook_c7'",
                    "--switch '5': expected T:NAME", "--switch 'x:passive': expected T:NAME",
                    "--switch 2:lqr_q10: 'lqr_q10' is not a --controller",
                    "--duration must be a positive number",
                    "unknown hardware 'magic'", "bag directory"):
        assert f"rig.sh: error: {message}" in p.stderr, (message, p.stderr)
    assert list(tmp_path.iterdir()) == []  # no bag, no logs: nothing started


def test_missing_bag_select_and_late_switch(tmp_path):
    p = rig("--scenario", "less", "--controller", "passive", "--select", "lqr_q10",
            "--switch", "25:passive")
    assert p.returncode == 2
    for message in ("--bag DIR is required", "--select 'lqr_q10' is not one of",
                    "--switch at 25 s is not before the end (20 s)"):
        assert message in p.stderr, (message, p.stderr)


def test_study_help_and_bad_options():
    p = subprocess.run([str(REPO / "run.sh"), "--help"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0 and "--full" in p.stdout
    assert "--seeds N" in p.stdout and "--seed-list" in p.stdout and "first seed" in p.stdout
    p = subprocess.run([str(REPO / "run.sh"), "--controllers", "nope"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "unknown controller preset 'nope'" in p.stderr
