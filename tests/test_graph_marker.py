"""The `graph` marker: tests that start nodes carry it, and the guard in conftest.py fails those
that start one without it (in the test process, as a node executable, or through a script)."""

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

INNER = '''
import subprocess
import time

import rclpy
from conftest import BIN


def test_unmarked_in_process_node():
    rclpy.init()


def test_unmarked_node_executable():
    subprocess.run([str(BIN / "passive_controller")], timeout=60)


def test_unmarked_help_is_allowed():
    done = subprocess.run([str(BIN / "passive_controller"), "--help"], capture_output=True,
                          timeout=60)
    assert done.returncode == 0


def test_unmarked_node_through_a_script_cannot_start():
    done = subprocess.run(["bash", "-c", f"{BIN}/passive_controller"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode != 0 and "ROS_DOMAIN_ID is not an integral number" in done.stderr


def test_marked_by_its_fixture(nodes):
    proc = nodes.start("passive_controller", params={"preset": "passive"})
    time.sleep(2.0)
    assert proc.poll() is None
'''


@pytest.mark.graph  # its inner session starts a node
def test_guard_fails_unmarked_tests_that_start_nodes(pytester):
    real = (TESTS / "conftest.py").read_text()
    anchor = "REPO = Path(__file__).resolve().parents[1]"
    assert anchor in real
    # the copy lives in a temporary directory: its REPO must still be this checkout
    pytester.makeconftest(real.replace(anchor, f"REPO = Path({str(TESTS.parent)!r})"))
    pytester.syspathinsert(TESTS)  # rosutil
    pytester.makeini("[pytest]\nmarkers =\n    graph: starts nodes\n")
    pytester.makepyfile(test_inner=INNER)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rf")
    result.assert_outcomes(passed=3, failed=2)
    out = result.stdout.str()
    assert "this test starts a ROS node in the test process (rclpy.init) but is not marked " \
        "`graph`" in out
    assert "this test starts the node executable passive_controller but is not marked " \
        "`graph`" in out


def test_every_test_starting_nodes_is_marked(request):
    """In this session: every collected test that uses a node fixture carries the marker."""
    for item in request.session.items:
        if {"nodes", "ros_domain"} & set(getattr(item, "fixturenames", ())):
            assert item.get_closest_marker("graph"), item.nodeid
