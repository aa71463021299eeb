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
from ..argtypes import parse_args, parser, subparser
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


EXIT_CODES = ("0 done; 1 recover: the input held no complete message (the output is a valid, empty file); "
              "2 bad input (not an MCAP file, unreadable input, unwritable output)")


def build_parser() -> argparse.ArgumentParser:
    p = parser("svea-mcap", __doc__.split("\n\n")[0],
               examples=("svea-mcap info runs/demo/graph/run.mcap", "svea-mcap info run.mcap --json",
                         "svea-mcap recover killed.mcap -o fixed.mcap"), exit_codes=EXIT_CODES)
    sub = p.add_subparsers(dest="cmd", required=True, metavar="SUBCOMMAND")
    r = subparser(sub, "recover", "turn a file from a killed recorder into a valid, indexed one",
                  description="Copy every complete record of INPUT (a file whose writer was killed: no summary, "
                              "perhaps a torn last chunk) into a finished, indexed OUTPUT.",
                  examples=("svea-mcap recover killed.mcap -o fixed.mcap",), exit_codes=EXIT_CODES)
    r.add_argument("input", help="the MCAP file of a killed recorder")
    r.add_argument("-o", "--output", required=True, help="where to write the recovered file (not the input)")
    i = subparser(sub, "info", "topics, types, counts, duration, metadata",
                  examples=("svea-mcap info run.mcap --json",), exit_codes=EXIT_CODES)
    i.add_argument("file", help="an MCAP file")
    i.add_argument("--json", action="store_true", help="print JSON instead of a table")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    p = build_parser()
    a = parse_args(p, argv)
    try:
        if a.cmd == "recover":
            rep = recover(a.input, a.output)
            print(rep.text())
            if rep.messages == 0:
                print(f"svea-mcap: {a.input}: no complete message to recover", file=sys.stderr)
                return 1
            return 0
        return _info(a.file, a.json)
    except (RecoveryError, RunFileError) as exc:
        print(f"svea-mcap: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
