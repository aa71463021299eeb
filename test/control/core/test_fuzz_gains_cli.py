"""Fuzzing ``svea-gains check`` with hypothesis (derandomized): any value for any flag
ends in a verdict (exit 0/1) or exit 2 with a one-line error naming a flag, never a
traceback."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from svea_control.cli.gains import main

FLAGS = ["--B", "--Kj", "--Dj", "--Kp", "--Kd", "--sigma", "--Lp", "--Ld", "--Li"]
number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                   st.sampled_from([0, 1e-300, 1e300, 1e120, -0.0]))
text = st.one_of(number.map(repr), st.lists(number, min_size=0, max_size=3).map(lambda v: ",".join(map(repr, v))),
                 st.sampled_from(["", ",", "x", "1,,2", "nan", "-inf", "1e", "0x10"]))


@settings(derandomize=True, deadline=None, max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(actuator=st.sampled_from(["sea", "svea"]), values=st.dictionaries(st.sampled_from(FLAGS), text, min_size=1))
def test_any_arguments_give_a_verdict_or_a_one_line_error(capsys, actuator, values) -> None:
    argv = ["check", "--actuator", actuator]
    for flag, v in values.items():
        argv.append(f"{flag}={v}")
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert code in (0, 1, 2), (argv, code, err)
    if code == 2:
        last = err.strip().splitlines()[-1]
        assert last.startswith("svea-gains") and "error:" in last and "--" in last, (argv, err)
    else:
        assert "sufficient condition" in out
