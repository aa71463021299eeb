"""Message definitions in rosbag2's ``ros2msg`` schema format, built from the
installed ``.msg`` files, and their RIHS01 type hashes.

rosbag2 stores the root ``.msg`` text followed, for each dependency (depth-first,
each once), by a line of 80 ``=``, ``MSG: pkg/Type`` and that type's text.
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

BUILTIN_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                           "int32", "uint32", "int64", "uint64", "string", "wstring"})
SEPARATOR = "=" * 80


class SchemaError(LookupError):
    """A message type whose definition cannot be found or parsed (names the type)."""


def _split(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/JointState' or 'sensor_msgs/JointState' -> ('sensor_msgs', 'JointState')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"{type_name!r}: expected pkg/msg/Type or pkg/Type")


def _prefixes() -> list[Path]:
    """AMENT_PREFIX_PATH's prefixes, then the Python environment's own (a venv with ROS
    from PyPI installs the message packages' share/ there, and needs no sourced setup)."""
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return out + [p for p in (Path(sys.prefix),) if p not in out]


def _find(pkg: str, name: str, suffix: str) -> Path:
    for prefix in _prefixes():
        f = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    raise SchemaError(f"{pkg}/msg/{name}: no {name}{suffix} under share/{pkg}/msg in AMENT_PREFIX_PATH "
                      f"({os.environ.get('AMENT_PREFIX_PATH', '')!r}) nor in {sys.prefix}")


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The installed ``.msg`` text of ``type_name``."""
    pkg, name = _split(type_name)
    return _find(pkg, name, ".msg").read_text()


_CONSTANT = re.compile(r"^\S+\s+\w+\s*=")


def dependencies(type_name: str) -> list[str]:
    """Direct non-builtin field types of ``type_name`` as 'pkg/Type', sorted."""
    pkg, _ = _split(type_name)
    deps = set()
    for raw in msg_text(type_name).splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or _CONSTANT.match(line) or len(line.split()) < 2:
            continue  # blank, comment or constant (TYPE NAME=value)
        t = re.sub(r"\[[^\]]*\]$", "", line.split()[0]).split("<=")[0]
        if t in BUILTIN_TYPES:
            continue
        if t == "Header":
            t = "std_msgs/Header"
        deps.add(t if "/" in t else f"{pkg}/{t}")
    return sorted(deps)


@lru_cache(maxsize=None)
def ros2msg_schema(type_name: str) -> str:
    """The full rosbag2 ``ros2msg`` schema text of ``type_name``."""
    out = [msg_text(type_name).rstrip("\n")]
    seen: set[str] = set()

    def visit(t: str) -> None:
        for d in dependencies(t):
            if d in seen:
                continue
            seen.add(d)
            out.append(f"{SEPARATOR}\nMSG: {d}\n{msg_text(d).rstrip(chr(10))}")
            visit(d)
    visit(type_name)
    return "\n".join(out) + "\n"


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """RIHS01 hash of ``type_name`` from the installed type-description JSON."""
    pkg, name = _split(type_name)
    data = json.loads(_find(pkg, name, ".json").read_text())
    full = f"{pkg}/msg/{name}"
    for h in data.get("type_hashes", []):
        if h.get("type_name") == full:
            return str(h["hash_string"])
    raise SchemaError(f"{full}: no type hash in {name}.json")
