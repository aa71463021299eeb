"""Every command line follows one convention: every option has help, defaults are shown,
the epilog has examples and the exit codes, and the descriptions carry no reST markup."""

from __future__ import annotations

import argparse
import importlib

import pytest

#: (module, main) of every command line the packages install or document
COMMANDS = [("svea_control.cli.gains", "svea-gains"), ("svea_control.cli.mcap_tool", "svea-mcap"),
            ("svea_sim.cli", "svea-sim"), ("svea_sim.analysis.cli", "svea-analyze"),
            ("svea_sim.bringup", "svea-bringup"), ("svea_control.hal.bus_load", "python -m svea_control.hal.bus_load"),
            ("svea_sim.virtual_device", "virtual_joint"), ("svea_control.tools.scenario_driver", "scenario_driver"),
            ("svea_sim.node_docs", "python -m svea_sim.node_docs")]


class _Captured(Exception):
    pass


def captured_parser(module: str, monkeypatch) -> argparse.ArgumentParser:
    """The parser ``module.main`` builds, taken at its parse call (nothing runs)."""
    box: list[argparse.ArgumentParser] = []

    def grab(self, args=None, namespace=None):
        box.append(self)
        raise _Captured

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", grab)
    main = importlib.import_module(module).main
    with pytest.raises(_Captured):
        main(["scenario_driver", "--help"] if module.endswith("scenario_driver") else ["--help"])
    return box[0]


def walk(p: argparse.ArgumentParser):
    yield p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in a.choices.values():
                yield from walk(sp)


@pytest.mark.parametrize("module,prog", COMMANDS)
def test_every_option_has_help_and_the_epilog_has_examples_and_exit_codes(module, prog, monkeypatch):
    top = captured_parser(module, monkeypatch)
    assert top.prog == prog
    for p in walk(top):
        for a in p._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert a.help and a.help.strip(), f"{p.prog}: {a.option_strings or a.dest} has no help"
        assert p.epilog and "examples:" in p.epilog, f"{p.prog}: no examples in the epilog"
        assert "exit codes: 0" in p.epilog and "2 bad input" in p.epilog, f"{p.prog}: exit codes not documented"
        assert "``" not in (p.description or "") and ":mod:" not in (p.description or ""), p.prog
        text = p.format_help()
        for a in p._actions:
            if a.option_strings and a.default is not None and a.default is not False \
                    and a.default != argparse.SUPPRESS and a.help:
                assert "(default:" in p._get_formatter()._get_help_string(a) or "%(default)" in a.help, \
                    f"{p.prog}: {a.option_strings[0]} does not show its default"
        assert "usage:" in text


def test_defaults_are_rendered_in_the_help(monkeypatch, capsys):
    from svea_sim import cli

    with pytest.raises(SystemExit) as e:
        cli.main(["map", "--help"])
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: 0)" in out and "(default: 3000.0)" in out and "(default: 100,10000)" in out and "examples:" in out


# --- --version: every command line, one version -----------------------------------------------

PACKAGES = ("svea_msgs_py", "svea_control", "svea_sim")


def package_xml_version(repo_root, pkg: str) -> str:
    import xml.etree.ElementTree as ET
    return ET.parse(repo_root / "src" / pkg / "package.xml").getroot().findtext("version").strip()


def console_scripts() -> list[str]:
    """Every console script the installed svea distributions declare."""
    from importlib.metadata import distribution
    return sorted(ep.name for pkg in PACKAGES for ep in distribution(pkg).entry_points
                  if ep.group == "console_scripts")


def test_the_three_packages_have_one_version(repo_root):
    from importlib.metadata import version as dist_version

    import svea_control
    import svea_msgs_py
    import svea_sim
    from svea_control.nodes import recorder
    from svea_control.version import version

    want = package_xml_version(repo_root, "svea_control")
    assert {package_xml_version(repo_root, p) for p in PACKAGES} == {want}, "package.xml versions differ"
    assert {dist_version(p) for p in PACKAGES} == {want}, "installed metadata differs from package.xml: make bootstrap"
    assert svea_control.__version__ == svea_sim.__version__ == svea_msgs_py.__version__ == want
    assert version() == recorder.VERSION == want
    for pkg in PACKAGES:   # setup.py takes it from package.xml, never a literal of its own
        assert "version=VERSION" in (repo_root / "src" / pkg / "setup.py").read_text()


def test_every_console_script_is_covered():
    assert {"svea-gains", "svea-mcap", "svea-sim", "svea-bringup", "svea-analyze", "control_node", "plant",
            "hardware", "hardware_sim", "torque_controller", "impedance_controller", "recorder", "scenario_driver",
            "virtual_joint"} <= set(console_scripts())


def test_every_installed_command_prints_its_version_and_exits_0(repo_root, ros_env):
    """The installed executables themselves (the nodes too: no ROS context, no node, at once)."""
    import subprocess
    import sys
    from pathlib import Path

    want = package_xml_version(repo_root, "svea_control")
    bindir = Path(sys.executable).parent
    cmds = {name: [str(bindir / name), "--version"] for name in console_scripts()}
    cmds["python -m svea_control.hal.bus_load"] = [sys.executable, "-m", "svea_control.hal.bus_load", "--version"]
    # the ROS arguments do not hide it; a node's --version after them is rcl's, not ours
    cmds["control_node"] += ["--ros-args", "-p", "joint:=sim", "-r", "__ns:=/svea"]
    procs = {name: subprocess.Popen(cmd, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name, cmd in cmds.items()}   # all at once: a start costs ~1 s each (rclpy's re-exec)
    failed = []
    for name, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        if proc.returncode != 0 or out != f"{name} {want}\n":
            failed.append(f"{name}: exit {proc.returncode}, stdout {out!r}, stderr {err[-500:]!r}")
    assert not failed, "\n".join(failed)


@pytest.mark.parametrize("module,prog", COMMANDS)
def test_every_parser_has_version(module, prog, capsys):
    from svea_control.version import version

    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as e:
        main(["scenario_driver", "--version"] if module.endswith("scenario_driver") else ["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"{prog} {version()}\n"


@pytest.mark.parametrize("module", ["svea_control.nodes.control_node", "svea_control.nodes.torque_controller",
                                    "svea_control.nodes.recorder", "svea_sim.nodes.hardware_sim",
                                    "svea_sim.nodes.plant"])
def test_a_node_answers_version_without_starting_ros(module, capsys, monkeypatch):
    import rclpy

    from svea_control.version import version

    def no_ros(*args, **kwargs):
        raise AssertionError("rclpy.init called for --version")

    monkeypatch.setattr(rclpy, "init", no_ros)
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as e:
        main(["/opt/ws/install/pkg/lib/pkg/the_node", "--version", "--ros-args", "-p", "rate_hz:=500.0"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"the_node {version()}\n"


def test_version_inside_the_ros_arguments_is_left_to_rcl():
    from svea_control.argtypes import exit_if_version

    exit_if_version(["node", "--ros-args", "--version"])     # rcl's to refuse: no exit here
    exit_if_version(["node", "-p", "--ros-args", "-p", "version:=1"])
    with pytest.raises(SystemExit):
        exit_if_version(["node", "--ros-args", "-p", "a:=1", "--", "--version"])
    with pytest.raises(SystemExit):
        exit_if_version(["node.py", "--version"])
