"""Each package.xml declares exactly what its code imports (by rosdep key), plus the ROS
packages its launch files start and the controller plugins they spawn, and the tests'
third-party imports are test dependencies: `rosdep install` on a robot PC must not miss
one, and no key is declared that nothing uses."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("svea_msgs_py", "svea_control", "svea_sim")

#: Python modules -> rosdep keys (ROS packages are their own key)
PY_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "can": "python3-can", "mcap": "python3-mcap-pip",
           "mcap_ros2": "python3-mcap-ros2-support-pip", "rosbags": "python3-rosbags-pip",
           "matplotlib": "python3-matplotlib", "scipy": "python3-scipy", "pytest": "python3-pytest",
           "hypothesis": "python3-hypothesis", "cantools": "python3-cantools-pip",
           "canopen": "python3-canopen-pip",
           "yourdfpy": "python3-yourdfpy-pip", "lxml": "python3-lxml"}
#: keys defined by the project's rosdep file (not in rosdistro)
PROJECT_KEYS = {"python3-mcap-pip", "python3-mcap-ros2-support-pip", "python3-rosbags-pip", "python3-cantools-pip",
                "python3-canopen-pip", "python3-yourdfpy-pip"}


def imports(files) -> set[str]:
    out: set[str] = set()
    for f in files:
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Import):
                out |= {a.name.split(".")[0] for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                out.add(n.module.split(".")[0])
    return {m for m in out if m not in sys.stdlib_module_names}


def keys(mods: set[str], own: set[str]) -> set[str]:
    return {PY_KEYS.get(m, m) for m in mods - own - {"setuptools"}}


def declared(pkg: str, tag: str) -> set[str]:
    root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
    return {e.text.strip() for e in root.iter(tag)} | {e.text.strip() for e in root.iter("depend")}


def launched(pkg: str) -> set[str]:
    """The packages of every Node(package=...)/LifecycleNode(package=...) in the package's
    launch files, and the plugin packages of the controllers they spawn (the
    ``type: pkg/Class`` entries of config/ros2_control/, which svea_control's launch file uses)."""
    out: set[str] = set()
    for f in (ROOT / "src" / pkg).glob("launch/*.py"):
        for n in ast.walk(ast.parse(f.read_text())):
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("Node", "LifecycleNode"):
                out |= {k.value.value for k in n.keywords
                        if k.arg == "package" and isinstance(k.value, ast.Constant)}
        if "ros2_control" in f.read_text():
            for c in (ROOT / "config" / "ros2_control").glob("*.yaml"):
                for section in yaml.safe_load(c.read_text()).values():
                    for v in section.get("ros__parameters", {}).values():
                        if isinstance(v, dict) and "type" in v:
                            out.add(v["type"].split("/")[0])
    return out - {pkg}


def test_launched_packages_are_found():
    assert {"robot_state_publisher", "controller_manager", "joint_state_broadcaster",
            "joint_trajectory_controller"} <= launched("svea_control")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_exec_depends_are_exactly_the_imports(pkg):
    code = [f for f in (ROOT / "src" / pkg).rglob("*.py") if f.name != "setup.py"]
    want = keys(imports(code), {pkg}) | launched(pkg)
    have = declared(pkg, "exec_depend")
    assert want - have == set(), f"{pkg}: imported but not declared: {sorted(want - have)}"
    assert have - want == set(), f"{pkg}: declared but never imported: {sorted(have - want)}"
    assert "python3-setuptools" in declared(pkg, "buildtool_depend")


def test_the_tests_imports_are_declared_test_or_exec_depends():
    local = {f.stem for f in (ROOT / "test").rglob("*.py")} | {"conftest"}
    want = keys(imports((ROOT / "test").rglob("*.py")), set(PACKAGES) | local)
    have = set().union(*(declared(p, "test_depend") | declared(p, "exec_depend") for p in PACKAGES)) | set(PACKAGES)
    assert want - have == set(), f"test imports not declared: {sorted(want - have)}"


def test_project_rosdep_keys_are_defined_and_pinned_in_requirements():
    defined = yaml.safe_load((ROOT / "rosdep" / "svea.yaml").read_text())
    reqs = (ROOT / "requirements.txt").read_text()
    used = set().union(*(declared(p, "exec_depend") | declared(p, "test_depend") for p in PACKAGES))
    for key in PROJECT_KEYS & used:
        assert key in defined, key
        for pip_name in defined[key]["ubuntu"]["pip"]["packages"]:
            assert f"\n{pip_name}==" in "\n" + reqs, pip_name
