"""The launch file, checked as far as it can be without ``launch`` (not on PyPI): it
parses, it is installed, and every argument, executable, node name and parameter file it
names exists."""

from __future__ import annotations

import ast
import configparser
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "src" / "svea_sim" / "launch" / "svea.launch.py"
MANAGED = {"torque_controller", "impedance_controller", "plant", "hardware"}


def tree() -> ast.Module:
    return ast.parse(LAUNCH.read_text(encoding="utf-8"), filename=str(LAUNCH))


def literal(name: str):
    for node in tree().body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets):
            try:
                return ast.literal_eval(node.value)
            except ValueError:
                return node.value
    raise AssertionError(f"{name} not assigned at module level")


def console_scripts(pkg: str) -> set[str]:
    text = (ROOT / "src" / pkg / "setup.py").read_text(encoding="utf-8")
    out = set()
    for n in ast.walk(ast.parse(text)):
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and " = " in n.value and ":" in n.value:
            out.add(n.value.split(" = ")[0].strip())
    return out


def node_actions() -> list[dict[str, object]]:
    """Every Node(...)/LifecycleNode(...) call with its literal keyword arguments."""
    calls = []
    for n in ast.walk(tree()):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("Node", "LifecycleNode"):
            kw = {k.arg: (k.value.value if isinstance(k.value, ast.Constant) else k.value) for k in n.keywords}
            calls.append({"kind": n.func.id, **kw})
    return calls


def test_it_parses_and_defines_generate_launch_description() -> None:
    names = {n.name for n in tree().body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names


def test_it_declares_the_documented_arguments_with_defaults() -> None:
    args = tree().body
    arguments = next(n for n in args if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "ARGUMENTS")
    names = [e.elts[0].value for e in arguments.value.elts]
    assert names == ["deployment", "joint", "params_file", "record", "output", "namespace"]
    for e in arguments.value.elts:
        assert len(e.elts) == 3 and isinstance(e.elts[2], ast.Constant) and e.elts[2].value, ast.dump(e)
    # the default params file: svea_control's share/config/ros/sim_main.yaml, shipped from config/
    default = arguments.value.elts[2].elts[1]
    parts = [c.value for c in ast.walk(default) if isinstance(c, ast.Constant)]
    assert sorted(parts) == sorted(["svea_control", "config", "ros", "sim_main.yaml"])
    assert (ROOT / "config" / "ros" / "sim_main.yaml").is_file()
    assert (ROOT / "src" / "svea_control" / "config").resolve() == (ROOT / "config").resolve()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for name in names:
        assert f"`{name}`" in readme, f"README does not document launch argument {name}"


def test_every_executable_it_names_is_an_entry_point_of_its_package() -> None:
    scripts = {pkg: console_scripts(pkg) for pkg in ("svea_control", "svea_sim")}
    pairs = set()
    for call in node_actions():
        if isinstance(call.get("package"), str) and isinstance(call.get("executable"), str):
            pairs.add((call["package"], call["executable"]))
    pairs |= set(literal("JOINTS").values())
    pairs |= {("svea_control", "torque_controller"), ("svea_control", "impedance_controller")}
    assert ("svea_control", "control_node") in pairs and ("svea_control", "recorder") in pairs
    for pkg, exe in pairs:
        assert exe in scripts[pkg], f"{pkg} has no executable {exe}"


def test_managed_nodes_are_lifecycle_nodes_named_as_the_node_declares() -> None:
    from svea_msgs_py import topics

    known = {topics.PLANT, topics.HARDWARE, topics.TORQUE_CONTROLLER, topics.IMPEDANCE_CONTROLLER}
    assert known == MANAGED
    for call in node_actions():
        if call["kind"] == "LifecycleNode":
            name = call.get("name")
            assert name is not None
            if isinstance(name, str):
                assert name in MANAGED, name
    assert set(literal("DEPLOYMENTS")) == {"composed", "split", "separate"}


def test_it_is_installed_where_ros2_launch_looks() -> None:
    text = (ROOT / "src" / "svea_sim" / "setup.py").read_text(encoding="utf-8")
    assert '("share/" + package_name + "/launch", ["launch/svea.launch.py"])' in text
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "src" / "svea_sim" / "setup.cfg")
    assert cfg.has_section("install")


def test_shipped_params_files_apply_in_any_namespace() -> None:
    import yaml

    for f in (ROOT / "config" / "ros").glob("*.yaml"):
        keys = list(yaml.safe_load(f.read_text(encoding="utf-8")))
        assert keys and all(k.startswith("/**/") for k in keys), (f.name, keys)
