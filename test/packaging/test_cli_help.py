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
            ("svea_sim.virtual_joint", "virtual_joint"), ("svea_control.tools.scenario_driver", "scenario_driver"),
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
