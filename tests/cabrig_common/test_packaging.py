"""Every package is a valid ament_python package whose console scripts resolve and whose
package.xml declares what it imports."""

import ast
import sys
import xml.etree.ElementTree as ET
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from setuptools import find_packages

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists())


def test_the_six_packages_are_there():
    assert PACKAGES == [
        "cab_controller", "cab_plant", "cabrig_common", "cabrig_study", "comfort_eval", "road_rig",
    ]


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_python_layout(pkg):
    root = SRC / pkg
    xml = ET.parse(root / "package.xml").getroot()
    assert xml.get("format") == "3" and xml.findtext("name") == pkg
    assert xml.find("export/build_type").text == "ament_python"
    assert (root / "resource" / pkg).exists()
    assert f"script_dir=$base/lib/{pkg}" in (root / "setup.cfg").read_text()
    assert pkg in find_packages(str(root)), f"{pkg}/__init__.py missing: colcon would skip it"


def test_every_console_script_resolves_to_a_callable():
    scripts = entry_points(group="console_scripts")
    scripts = [e for e in scripts if e.module.split(".")[0] in PACKAGES]
    names = {e.name for e in scripts}
    for exe in ("plant_node", "road_rig_node", "road_export", "passive_controller",
                "skyhook_controller", "modal_skyhook_controller", "lqr_controller", "damper_mux",
                "controller_select", "bag_recorder_node", "comfort_monitor_node", "comfort_eval",
                "cabrig_study", "cabrig_sweep", "cabrig_tune", "plant_with_recorder",
                "plant_with_mux"):
        assert exe in names
    for e in scripts:
        assert callable(e.load()), e.name


# ---- package.xml declares what the package imports ------------------------------------------
# import name -> rosdep key. Keys from rosdistro's rosdep/python.yaml where one exists; mcap, lz4,
# zstandard, optuna and tqdm (the pinned versions) get pip keys in rosdep/cabrig.yaml.
# Workspace packages and ROS interface packages (*_msgs, *_interfaces) are their own key.
IMPORT_KEYS = {
    "rclpy": "rclpy",
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "yaml": "python3-yaml",
    "rosbags": "python3-rosbags-pip",
    "mcap": "python3-mcap-pip",
    "lz4": "python3-lz4-pip",
    "zstandard": "python3-zstandard-pip",
    "optuna": "python3-optuna-pip",
    "tqdm": "python3-tqdm-pip",
}
PROJECT_ROSDEP = SRC.parent / "rosdep" / "cabrig.yaml"


def imports_of(pkg: str) -> set[str]:
    """Top-level names of every absolute import in the package's modules (not setup.py)."""
    found = set()
    for path in (SRC / pkg / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split(".")[0])
    return found - {pkg} - set(sys.stdlib_module_names)


def rosdep_key(name: str) -> str:
    if name in PACKAGES or name.endswith(("_msgs", "_interfaces")):
        return name
    assert name in IMPORT_KEYS, f"import {name!r}: add its rosdep key to IMPORT_KEYS"
    return IMPORT_KEYS[name]


def exec_depends(pkg: str) -> set[str]:
    xml = ET.parse(SRC / pkg / "package.xml").getroot()
    return {e.text for tag in ("exec_depend", "depend") for e in xml.findall(tag)}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_exactly_what_the_package_imports(pkg):
    needed = {rosdep_key(name) for name in imports_of(pkg)}
    declared = exec_depends(pkg)
    assert needed - declared == set(), f"{pkg}/package.xml lacks exec_depend"
    assert declared - needed == set(), f"{pkg}/package.xml declares what it does not import"


def test_project_rosdep_keys_are_defined():
    """Keys outside rosdistro are defined (as pip packages) in rosdep/cabrig.yaml."""
    import yaml

    own = yaml.safe_load(PROJECT_ROSDEP.read_text())
    used = {k for pkg in PACKAGES for k in exec_depends(pkg) if k.endswith("-pip")}
    for key in used - {"python3-rosbags-pip"}:  # python3-rosbags-pip is in rosdistro
        assert key in own, f"{key} not defined in {PROJECT_ROSDEP.name}"
        for os_name in ("ubuntu", "debian"):
            assert own[key][os_name]["pip"]["packages"], (key, os_name)
    assert set(own) <= set(IMPORT_KEYS.values())  # nothing defined that no package uses
