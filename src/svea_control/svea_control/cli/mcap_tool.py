"""``svea-mcap``: recover a recording from a killed recorder, or summarise a file.

    svea-mcap recover IN.mcap -o OUT.mcap
    svea-mcap info RUN.mcap [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from ..recording.reader import RunFileError, read_raw
from .argtypes import parse_args
from ..recording.recover import RecoveryError, recover


def _info(path: str, as_json: bool) -> int:
    run = read_raw(path)
    topics = {t: {"type": run.types[t], "messages": run.count(t)} for t in sorted(run.types)}
    t_all = [t for lst in run.log_times.values() for t in (lst[0], lst[-1]) if lst]
    out = {"file": path, "messages": sum(run.count(t) for t in run.types), "topics": topics,
           "duration_s": (max(t_all) - min(t_all)) * 1e-9 if t_all else 0.0, "metadata": sorted(run.metadata)}
    if as_json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{path}: {out['messages']} messages, {out['duration_s']:.3f} s")
    for t, d in topics.items():
        print(f"  {t:28s} {d['type']:40s} {d['messages']:9d}")
    print("  metadata: " + ", ".join(out["metadata"]))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="svea-mcap", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("recover", help="turn a file from a killed recorder into a valid, indexed one")
    r.add_argument("input")
    r.add_argument("-o", "--output", required=True)
    i = sub.add_parser("info", help="topics, types, counts, duration, metadata")
    i.add_argument("file")
    i.add_argument("--json", action="store_true")
    a = parse_args(p, argv)
    try:
        if a.cmd == "recover":
            print(recover(a.input, a.output).text())
            return 0
        return _info(a.file, a.json)
    except (RecoveryError, RunFileError) as exc:
        print(f"svea-mcap: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
