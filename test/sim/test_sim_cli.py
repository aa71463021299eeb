"""The svea-sim command line, in-process (svea_sim.cli.main) and once as a
subprocess.  Runs are kept short with --duration; each command runs once per
module."""

import json
import os
import subprocess
import sys

from pathlib import Path

import pytest

import svea_control
import svea_sim
from svea_sim import cli

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("cli")


@pytest.fixture(scope="module")
def fig9(out):
    j, p = out / "fig9.json", out / "fig9.png"
    assert cli.main(["fig9", "--duration", "8", "--json", str(j), "--plot", str(p)]) == 0
    return json.loads(j.read_text()), p


def test_fig9_json_and_plot(fig9):
    rows, png = fig9
    assert isinstance(rows, list) and [r["sigma"] for r in rows] == [5.0, 6.0, 7.0]
    for r in rows:
        assert {"sigma", "stable", "growth_rate"} <= set(r)
        assert isinstance(r["stable"], bool)
        assert r["stable"] == (r["growth_rate"] < 0)
    g = {r["sigma"]: r["growth_rate"] for r in rows}
    # Fig. 9 (K_j = 200, K_e = 10000 by default): 5 diverges, 6 slowly converges, 7 faster
    assert g[5.0] > 0 and g[7.0] < g[6.0] < 0
    assert_png(png)


@pytest.fixture(scope="module")
def sweep_subprocess(out):
    """The one real subprocess: `python -m svea_sim.cli sweep ...`."""
    j, p = out / "sweep.json", out / "sweep.png"
    cmd = [sys.executable, "-m", "svea_sim.cli", "sweep", "--ideal", "--ke", "10000", "--kj", "200",
           "--sigma", "5,6", "--duration", "8", "--json", str(j), "--plot", str(p)]
    # the packages as this test session imported them (PYTHONPATH may be relative to the repo)
    paths = [str(Path(m.__file__).resolve().parents[1]) for m in (svea_sim, svea_control)]
    paths += [str(Path(p).resolve()) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, cwd=out)
    return proc, j, p


def test_sweep_subprocess(sweep_subprocess):
    proc, j, p = sweep_subprocess
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(j.read_text())
    assert len(rows) == 2
    for r in rows:
        assert set(r) == {"K_e", "K_j", "sigma", "stable", "condition", "growth_rate"}
        assert r["K_e"] == 10000.0 and r["K_j"] == 200.0
    by = {r["sigma"]: r for r in rows}
    # (48) for K_j = 200 needs sigma > 5.52: violated at 5, met at 6
    assert by[5.0]["condition"] is False and by[6.0]["condition"] is True
    assert by[5.0]["stable"] is False and by[6.0]["stable"] is True
    assert "2 cells" in proc.stdout
    assert_png(p)


@pytest.fixture(scope="module")
def collision(out):
    j, p = out / "collision.json", out / "collision.png"
    assert cli.main(["collision", "--actuator", "svea", "--kd", "20", "--duration", "8",
                     "--json", str(j), "--plot", str(p)]) == 0
    return json.loads(j.read_text()), p


def test_collision_json_and_plot(collision):
    """Only 2 s after the collision here (--duration 8): the verdict is not asserted
    (the 12 s runs of test_collision.py check it); the fields must be there."""
    s, png = collision
    assert isinstance(s["stable_after_collision"], bool)
    assert 0.0 <= s["saturation_fraction_after_collision"] < 0.1
    assert s["final_saturation_fraction"] < 0.1  # SvEA: no chattering
    assert s["bounce_peaks"] and s["bounce_peaks"][0] > 0.0
    assert s["law"] == "svea_tc_df" and s["K_d"] == 20.0
    assert s["simulated_seconds"] == pytest.approx(8.0)
    assert s["t_collision"] == 6.0
    assert_png(png)


def _exit_code(argv, capsys):
    with pytest.raises(SystemExit) as ei:
        cli.main(argv)
    return ei.value.code, capsys.readouterr().err


def test_actuator_system_mismatch_exits_2(capsys):
    code, err = _exit_code(["collision", "--actuator", "sea", "--kd", "20", "--system", "table2_svea"], capsys)
    assert code == 2
    assert "--actuator" in err and "table2_svea" in err


def test_svea_law_on_sea_system_exits_2(capsys):
    code, err = _exit_code(["collision", "--actuator", "svea", "--system", "table2_sea"], capsys)
    assert code == 2
    assert "D_j" in err


@pytest.mark.parametrize("kd", ["-5", "0"])
def test_bad_kd_exits_2(capsys, kd):
    code, err = _exit_code(["collision", "--actuator", "svea", f"--kd={kd}", "--duration", "8"], capsys)
    assert code == 2
    assert "--kd" in err and "> 0" in err


@pytest.mark.parametrize("argv,names", [
    (["fig9", "--duration", "nan"], "--duration"),
    (["fig9", "--duration", "-1"], "--duration"),
    (["fig9", "--duration", "0"], "--duration"),
    (["run", "--duration", "nan"], "--duration"),
    (["fig9", "--dt", "0"], "--dt"),
    (["fig9", "--dt", "nan"], "--dt"),
    (["fig9", "--sigma", ","], "--sigma"),
    (["fig9", "--sigma", "5,inf"], "--sigma"),
    (["fig9", "--ke", "-100", "--duration", "4"], "K_e"),
    (["fig9", "--ke", "nan"], "--ke"),
    (["sweep", "--ke", "-100", "--duration", "4"], "K_e"),
    (["fig9", "--duration", "0.01"], "too short"),
    (["fig9", "--duration", "1"], "too short"),
    (["run", "--system", "missing.yaml"], "missing.yaml: no such config file"),
    (["fig9", "--duration", "4", "--kj", "400", "--sigma", "8", "--json", "/proc/x/y.json"], "cannot write"),
])
def test_bad_arguments_exit_2_with_one_line(capsys, argv, names):
    code, err = _exit_code(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert names in lines[-1] and "Traceback" not in err, err
    assert "missing.yaml.yaml" not in err


def test_bad_number_list_exits_2(capsys):
    code, err = _exit_code(["sweep", "--sigma", "5,x"], capsys)
    assert code == 2 and "--sigma" in err


@pytest.fixture(scope="module")
def demo(out):
    d = out / "demo"
    assert cli.main(["demo", "--out", str(d), "--duration", "8"]) == 0
    return d


def test_demo_outputs(demo):
    names = ("svea_kd20", "sea_kd20", "sea_kd5")
    for n in names:
        assert_png(demo / f"{n}.png")
    summary = json.loads((demo / "summary.json").read_text())
    assert set(summary) == set(names)
    for n in names:
        s = summary[n]
        assert {"stable_after_collision", "saturation_fraction_after_collision", "bounce_peaks", "plot"} <= set(s)
        assert s["simulated_seconds"] == pytest.approx(8.0)
    assert summary["svea_kd20"]["law"] == "svea_tc_df" and summary["svea_kd20"]["K_d"] == 20.0
    assert summary["sea_kd20"]["law"] == "sea_tc_df" and summary["sea_kd20"]["K_d"] == 20.0
    assert summary["sea_kd5"]["law"] == "sea_tc_df" and summary["sea_kd5"]["K_d"] == 5.0
    for n in names:
        assert isinstance(summary[n]["stable_after_collision"], bool)
    # the SEA with K_d = 20 chatters on the motor limit, the SvEA does not (Fig. 12a / 13)
    assert summary["sea_kd20"]["final_saturation_fraction"] > 0.1
    assert summary["svea_kd20"]["final_saturation_fraction"] < 0.05
    md = (demo / "summary.md").read_text()
    assert md.startswith("# ") and all(f"| {n} |" in md for n in names)


def test_strict_exits_1_when_a_judged_run_is_unstable(capsys):
    """Fig. 9's sigma = 5 grows (the paper's unstable border case); sigma = 7 decays."""
    from svea_sim.cli import main
    assert main(["fig9", "--sigma", "5,7", "--strict", "--duration", "10"]) == 1
    assert "unstable (--strict)" in capsys.readouterr().err
    assert main(["fig9", "--sigma", "7", "--strict", "--duration", "10"]) == 0
    assert main(["fig9", "--sigma", "5,7", "--duration", "10"]) == 0     # without --strict: a report
