"""Loopback by default: the shipped Fast DDS profile, the environment rules, sockets of a real
node, and the clean-up of stale shared memory."""

import fcntl
import ipaddress
import os
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_for
from rosutil import TestNode
from sensor_msgs.msg import JointState

from cabrig_common import dds, msgs, names, qos
from cabrig_common.procs import SHM, shm_files_locked_by

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
LOOPBACK = ipaddress.ip_address("127.0.0.1")


# ---- the profile and the rules --------------------------------------------------------------

def test_profile_uses_only_shm_and_udp_on_loopback():
    root = ET.parse(dds.profile_path()).getroot()
    kinds = {t.findtext(f"{NS}transport_id"): t for t in root.iter(f"{NS}transport_descriptor")}
    assert {t.findtext(f"{NS}type") for t in kinds.values()} == {"SHM", "UDPv4"}
    udp = next(t for t in kinds.values() if t.findtext(f"{NS}type") == "UDPv4")
    assert [a.text for a in udp.iter(f"{NS}address")] == ["127.0.0.1"]
    (part,) = [p for p in root.iter(f"{NS}participant") if p.get("is_default_profile") == "true"]
    rtps = part.find(f"{NS}rtps")
    assert rtps.findtext(f"{NS}useBuiltinTransports") == "false"
    assert [t.text for t in rtps.iter(f"{NS}transport_id")] == list(kinds)
    builtin = rtps.find(f"{NS}builtin")
    for lst in ("metatrafficUnicastLocatorList", "initialPeersList"):
        assert [a.text for a in builtin.find(f"{NS}{lst}").iter(f"{NS}address")] == ["127.0.0.1"]
    assert builtin.find(f"{NS}metatrafficMulticastLocatorList") is None
    dds.check_profile(dds.profile_path())


def test_profile_elements_exist_in_the_installed_fast_dds_schema():
    """Every element the profile uses is declared in the XSD shipped with the Fast DDS wheels
    (2.14); Fast DDS ignores a profile it cannot parse and falls back to every interface.
    (The whole file also validates against that XSD with lxml, not a cabrig dependency.)"""
    xsd = Path(sys.prefix) / "share" / "fastRTPS_profiles.xsd"
    if not xsd.exists():
        pytest.skip("no fastRTPS_profiles.xsd in this environment")
    xs = "{http://www.w3.org/2001/XMLSchema}"
    declared = {e.get("name") for e in ET.parse(xsd).getroot().iter(f"{xs}element")}
    used = {e.tag.replace(NS, "") for e in ET.parse(dds.profile_path()).getroot().iter()}
    assert used - declared == set()


@pytest.mark.parametrize(("env", "expected"), [
    ({}, {"profile": True, "range": "SYSTEM_DEFAULT"}),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, {"profile": True, "range": "SYSTEM_DEFAULT"}),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, {"profile": True, "range": "SUBNET"}),
    ({"CABRIG_DDS_PROFILE": "loopback"}, {"profile": True, "range": "SYSTEM_DEFAULT"}),
    ({"CABRIG_DDS_PROFILE": "none"}, {"profile": False, "range": "LOCALHOST"}),
    ({"CABRIG_DDS_PROFILE": "none", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
     {"profile": False, "range": "SUBNET"}),
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}, {"profile": False, "range": "LOCALHOST"}),
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}, {"profile": False, "range": "LOCALHOST"}),
])
def test_network_defaults(env, expected):
    out = dict(env)
    dds.apply_network_defaults(out)
    shipped = str(dds.profile_path())
    if expected["profile"]:
        assert out["FASTRTPS_DEFAULT_PROFILES_FILE"] == shipped
        assert out["FASTDDS_DEFAULT_PROFILES_FILE"] == shipped
    else:
        assert shipped not in out.values()
    assert out["ROS_AUTOMATIC_DISCOVERY_RANGE"] == expected["range"]
    assert dds.network_defaults(out) == {}  # applying twice changes nothing (nested scripts)


def test_opting_out_in_a_shell_where_the_profile_was_set():
    env = {}
    dds.apply_network_defaults(env)
    env["CABRIG_DDS_PROFILE"] = "none"
    dds.apply_network_defaults(env)
    assert not set(dds.PROFILE_VARS) & set(env)


def test_bad_choice_and_broken_profile_are_refused(tmp_path):
    with pytest.raises(dds.DdsSetupError, match="CABRIG_DDS_PROFILE='wan'; valid: loopback"):
        dds.network_defaults({"CABRIG_DDS_PROFILE": "wan"})
    bad = tmp_path / "p.xml"
    for text, why in (("<dds><profiles", "unclosed token"),
                      ("<dds/>", "no default participant profile")):
        bad.write_text(text)
        with pytest.raises(dds.DdsSetupError, match=why):
            dds.check_profile(bad)
    with pytest.raises(dds.DdsSetupError, match="No such file"):
        dds.check_profile(tmp_path / "missing.xml")


def test_env_sh_exports_the_default(tmp_path):
    repo = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items()
           if k not in ("ROS_AUTOMATIC_DISCOVERY_RANGE", *dds.PROFILE_VARS)}
    env["CABRIG_VENV"] = sys.prefix

    def exported(**extra):
        cmd = f'source "{repo}/scripts/env.sh" >/dev/null && env'
        out = subprocess.run(["bash", "-c", cmd], env=dict(env, **extra), capture_output=True,
                             text=True, timeout=120, check=True).stdout
        return dict(line.split("=", 1) for line in out.splitlines() if "=" in line)

    got = exported()
    assert got["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds.profile_path())
    assert got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    got = exported(CABRIG_DDS_PROFILE="none")
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in got
    assert got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


# ---- sockets of real nodes ------------------------------------------------------------------

def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return inodes


def _hex_address(text: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    ip, port = text.split(":")
    raw = bytes.fromhex(ip)
    if len(raw) == 4:
        return ipaddress.IPv4Address(raw[::-1])
    return ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))


def bound_sockets(pid: int) -> list[tuple[str, str, int]]:
    """(protocol, local address, port) of every IP socket process `pid` holds
    (/proc/<pid>/fd matched against /proc/<pid>/net/{udp,udp6,tcp,tcp6})."""
    inodes = _socket_inodes(pid)
    found = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        lines = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        for line in lines:
            cols = line.split()
            if cols[9] in inodes:
                found.append((proto, str(_hex_address(cols[1])), int(cols[1].split(":")[1], 16)))
    return found


def _start_controller(nodes, **env):
    return nodes.start("passive_controller", params={"preset": "passive"}, env=env)


def _answers(tn: TestNode, timeout: float = 30.0) -> bool:
    """A state published by the test node is answered by the controller (discovery and data
    over the profile's transports)."""
    topic = names.controller_command_topic("passive")
    tn.collect(JointState, topic, qos.STREAM)
    pub = tn.node.create_publisher(JointState, names.STATE, qos.STREAM)

    def answered():
        pub.publish(msgs.joint_state(names.STATE_NAMES, 0, position=np.zeros(8),
                                     velocity=np.zeros(8)))
        return wait_for(lambda: tn.messages(topic), 0.3)

    return wait_for(answered, timeout)


def test_a_node_binds_only_loopback_and_still_talks(nodes):
    proc = _start_controller(nodes)
    tn = TestNode("socket_probe")
    try:
        assert _answers(tn), NodesOutput(proc)
        socks = bound_sockets(proc.pid)
        mine = bound_sockets(os.getpid())  # the test node uses the profile too
    finally:
        tn.close()
    assert socks and all(p == "udp" for p, _, _ in socks), socks
    assert {a for _, a, _ in socks} == {"127.0.0.1"}, socks
    assert {a for _, a, _ in mine} <= {"127.0.0.1"}, mine


def test_opting_out_binds_every_interface_again(nodes):
    """CABRIG_DDS_PROFILE=none is Fast DDS's default: sockets on 0.0.0.0 (measured before the
    profile: every process also bound the machine's external address)."""
    unset = dict.fromkeys(("ROS_AUTOMATIC_DISCOVERY_RANGE", *dds.PROFILE_VARS))
    proc = _start_controller(nodes, CABRIG_DDS_PROFILE="none", **unset)
    assert wait_for(lambda: proc.poll() is None and any(
        a == "0.0.0.0" for _, a, _ in bound_sockets(proc.pid)), 30), NodesOutput(proc)


class NodesOutput:
    """Lazy assertion message: the node's log."""

    def __init__(self, proc):
        self.proc = proc

    def __repr__(self):
        return self.proc.log_path.read_text(errors="replace")[-2000:]


# ---- shared memory ---------------------------------------------------------------------------

def _free_port_name() -> str:
    for port in range(65535, 60000, -1):
        if not any((SHM / f"fastrtps_port{port}{s}").exists() for s in ("", "_el", "_sl")):
            return f"fastrtps_port{port}"
    raise AssertionError("no free fake port name")


def _fake_segment(name: str) -> list[Path]:
    files = [SHM / name, SHM / f"{name}_el"]
    if name.startswith("fastrtps_port"):
        files.append(SHM / f"sem.{name}_mutex")
    for f in files:
        f.write_bytes(b"")
    return files


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_clean_shm_removes_dead_owners_files_and_keeps_held_ones():
    """Stale = no process holds the lock file (what a SIGKILLed Fast DDS process leaves)."""
    stale_port = _fake_segment(_free_port_name())
    stale_seg = _fake_segment("fastrtps_" + os.urandom(8).hex())
    live_seg = _fake_segment("fastrtps_" + os.urandom(8).hex())
    lock = open(live_seg[1], "rb")
    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a live Fast DDS process holds it
    try:
        summary = dds.clean_shm()
        assert "stale" in summary and "failed" not in summary and "not found" not in summary
        assert not any(f.exists() for f in stale_port + stale_seg), summary
        assert all(f.exists() for f in live_seg)
    finally:
        lock.close()
        for f in stale_port + stale_seg + live_seg:
            f.unlink(missing_ok=True)


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_sigkilled_node_segments_are_cleaned_live_ones_stay(nodes):
    victim = _start_controller(nodes)
    survivor = nodes.start("passive_controller", params={"preset": "passive"})
    assert wait_for(lambda: shm_files_locked_by(victim.pid) and
                    shm_files_locked_by(survivor.pid), 30)
    left = {f for f in shm_files_locked_by(victim.pid) if f.name.endswith("_el")}
    kept = shm_files_locked_by(survivor.pid)
    victim.send_signal(signal.SIGKILL)
    victim.wait(10)
    # what a SIGKILL leaves behind; another live participant of Fast DDS may reclaim some of
    # it first (seen once in a clean-clone run), so only what is left is checked below
    left = {f for f in left if f.exists()}
    dds.clean_shm()
    assert not any(f.exists() or Path(str(f)[:-3]).exists() for f in left)
    assert all(f.exists() for f in kept) and survivor.poll() is None


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_rig_sh_cleans_at_start_once_per_command(tmp_path):
    """rig.sh cleans before it even checks its options; a nested run (CABRIG_SHM_CLEANED
    inherited from run.sh, a study or this test session) leaves it to the outer command."""
    rig = Path(__file__).resolve().parents[2] / "scripts" / "rig.sh"
    bad = ["--scenario", "nope", "--controller", "passive", "--bag", str(tmp_path / "b")]
    env = dict(os.environ, CABRIG_VENV=sys.prefix)
    files = _fake_segment(_free_port_name())
    try:
        env["CABRIG_SHM_CLEANED"] = "1"
        subprocess.run([str(rig), *bad], env=env, capture_output=True, timeout=120)
        assert all(f.exists() for f in files)
        del env["CABRIG_SHM_CLEANED"]
        done = subprocess.run([str(rig), *bad], env=env, capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 2 and "scenario" in done.stderr, done.stderr
        assert not any(f.exists() for f in files), done.stderr
    finally:
        for f in files:
            f.unlink(missing_ok=True)
