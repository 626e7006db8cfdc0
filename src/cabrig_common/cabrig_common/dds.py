"""Where cabrig's DDS traffic may go, and clean-up of Fast DDS shared memory (no rclpy).

**Loopback by default.** `network_defaults(environ)` returns the environment variables that
make a process use the Fast DDS profile shipped in `config/fastdds_loopback.xml` (shared memory
plus UDPv4 on 127.0.0.1 only, no multicast, discovery by unicast to 127.0.0.1): every socket a
participant opens is bound to 127.0.0.1. scripts/env.sh exports them (`python -m
cabrig_common.dds env`), the node runner applies them before `rclpy.init` (so `ros2 run` gets
them too) and so do the tests. The rules:

- `CABRIG_DDS_PROFILE=none`: cabrig sets no profile (Fast DDS's own defaults, or the user's;
  the shipped one is removed again if an outer script had set it);
  `ROS_AUTOMATIC_DISCOVERY_RANGE` defaults to LOCALHOST as before. This is the opt-out for
  spreading nodes over machines (README, "Several machines").
- A profile of the user's own (`FASTRTPS_DEFAULT_PROFILES_FILE` or
  `FASTDDS_DEFAULT_PROFILES_FILE` set) is kept; the range defaults to LOCALHOST.
- Otherwise (`CABRIG_DDS_PROFILE` unset or `loopback`) both variables point at the shipped
  profile, and `ROS_AUTOMATIC_DISCOVERY_RANGE` unset or LOCALHOST becomes SYSTEM_DEFAULT:
  under LOCALHOST rmw_fastrtps (Jazzy) adds a shared-memory and a UDPv4 transport of its own,
  on every interface, to whatever the profile says (measured: send sockets on 0.0.0.0 and on the
  external address), while SYSTEM_DEFAULT leaves the transports to the profile. Traffic stays
  on this machine either way; with the profile no socket even binds another interface.

**Shared memory.** A process killed with SIGKILL leaves its Fast DDS segments in /dev/shm.
`clean_shm()` runs Fast DDS's own tool (`fastdds shm clean`), which removes only segments and
ports whose lock file no live process holds; ./run.sh, scripts/rig.sh and the test session call it
at start, once per top-level command (`CABRIG_SHM_CLEANED`, scripts/env.sh).
"""

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
CHOICE_VAR = "CABRIG_DDS_PROFILE"
CHOICES = ("loopback", "none")
RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
_NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


class DdsSetupError(RuntimeError):
    """The DDS environment cannot be set up as asked (bad choice, broken profile)."""


def profile_path() -> Path:
    """The shipped loopback profile (inside the Python package, so editable installs find it)."""
    return Path(__file__).resolve().parent / "config" / "fastdds_loopback.xml"


def check_profile(path: Path) -> None:
    """Refuse a profile file Fast DDS would not use as the loopback default.

    Fast DDS falls back to its own defaults (every interface, multicast) when the file is
    missing or unreadable, so a broken file must stop the start instead."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise DdsSetupError(f"Fast DDS profile {path}: {exc}") from exc
    default = [p for p in root.iter(f"{_NS}participant") if p.get("is_default_profile") == "true"]
    if not default:
        raise DdsSetupError(f"Fast DDS profile {path}: no default participant profile")
    builtin = default[0].findtext(f"{_NS}rtps/{_NS}useBuiltinTransports")
    if builtin != "false":
        raise DdsSetupError(f"Fast DDS profile {path}: builtin transports not switched off")


def _is_shipped(value: str) -> bool:
    try:
        return Path(value).resolve() == profile_path()
    except OSError:
        return False


def network_defaults(environ=None) -> dict[str, str | None]:
    """The variables to set (only those that change; None: unset) for cabrig's network default."""
    env = os.environ if environ is None else environ
    choice = env.get(CHOICE_VAR, "") or "loopback"
    if choice not in CHOICES:
        raise DdsSetupError(
            f"{CHOICE_VAR}={choice!r}; valid: loopback (default: the shipped loopback profile), "
            "none (no cabrig profile, e.g. to spread nodes over machines)"
        )
    out: dict[str, str | None] = {}
    users = [env[v] for v in PROFILE_VARS if env.get(v)]
    ours = bool(users) and all(_is_shipped(v) for v in users)  # set by an outer cabrig script
    if choice == "loopback" and (ours or not users):
        path = profile_path()
        check_profile(path)
        out.update({v: str(path) for v in PROFILE_VARS if env.get(v) != str(path)})
        if env.get(RANGE_VAR, "") in ("", "LOCALHOST"):
            out[RANGE_VAR] = "SYSTEM_DEFAULT"
        return out
    if choice == "none" and ours:  # opted out in a shell where env.sh had set the profile
        out.update(dict.fromkeys(v for v in PROFILE_VARS if v in env))
    if not env.get(RANGE_VAR):
        out[RANGE_VAR] = "LOCALHOST"
    return out


def apply_network_defaults(environ=None) -> dict[str, str | None]:
    """Set `network_defaults` in `environ` (default os.environ); returns what changed."""
    env = os.environ if environ is None else environ
    changes = network_defaults(env)
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return changes


def clean_shm(timeout: float = 30.0) -> str:
    """Remove stale Fast DDS shared-memory files with `fastdds shm clean`; returns its summary.

    The tool deletes a segment or port only when no process holds its lock file (its owner is
    gone); segments of running processes stay."""
    tool = shutil.which("fastdds")
    if tool is None:
        return "fastdds tool not found: stale shared-memory segments not cleaned"
    done = subprocess.run([tool, "shm", "clean"], capture_output=True, text=True,
                          timeout=timeout, check=False)
    if done.returncode != 0:
        return f"fastdds shm clean failed ({done.returncode}): {done.stderr.strip()[-300:]}"
    found = {kind: int(n) for n, kind in re.findall(r"(\d+) zombie (ports|segments) cleaned",
                                                    done.stdout)}
    return (f"fastdds shm clean: {found.get('ports', 0)} stale ports, "
            f"{found.get('segments', 0)} stale segments removed")


def _shell_quote(value: str) -> str:
    return "'" + value.replace("'", "'\\''") + "'"


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args == ["env"]:
        try:
            changes = network_defaults()
        except DdsSetupError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for k, v in changes.items():
            print(f"unset {k}" if v is None else f"export {k}={_shell_quote(v)}")
        return 0
    if args in (["clean-shm"], ["clean-shm", "--quiet"]):
        summary = clean_shm()
        if "--quiet" not in args or " 0 stale ports, 0 stale segments" not in summary:
            print(summary, file=sys.stderr)
        return 0
    print("usage: python -m cabrig_common.dds env | clean-shm [--quiet]\n"
          "  env        print the shell exports of cabrig's DDS network default\n"
          "  clean-shm  remove stale Fast DDS shared-memory files (fastdds shm clean)",
          file=sys.stderr)
    return 0 if args in (["-h"], ["--help"]) else 2


if __name__ == "__main__":
    sys.exit(main())
