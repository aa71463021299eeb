"""The two pin files stay in step: every package of requirements.txt (.venv) is pinned in
requirements-py312.txt (.venv312, the robot PC's Python of `make test-py312`), and both pin
every line exactly, so that a package added to one is not forgotten in the other."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def pins(name: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in (ROOT / name).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9._-]+)(\[[A-Za-z0-9,._-]+\])?==([A-Za-z0-9.+!-]+)", line)
        assert m, f"{name}: not an exact pin: {line!r}"
        key = re.sub(r"[-_.]+", "-", m.group(1)).lower()      # PEP 503 normalised name
        assert key not in out, f"{name}: {key} pinned twice"
        out[key] = m.group(3)
    return out


def test_every_main_requirement_is_pinned_for_py312():
    main, py312 = pins("requirements.txt"), pins("requirements-py312.txt")
    # pin 4 (numpy 2) pulls these in; pin 2.7, the newest for numpy 1.26, predates them
    # (hpp-fcl and cmeel-tinyxml in their place)
    pin4_only = {"libpinocchio", "coal", "libcoal", "cmeel-tinyxml2"}
    assert not set(main) - set(py312) - pin4_only, "pinned in requirements.txt, not in requirements-py312.txt"
    assert {"hpp-fcl", "cmeel-tinyxml"} <= set(py312) and py312["pin"] == "2.7.0"
    assert py312["numpy"] == "1.26.4"
