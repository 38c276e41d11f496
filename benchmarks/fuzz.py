"""Fuzz the ``.mcdf`` reader, the import readers and the SVG source for longer than CI does.

    python benchmarks/fuzz.py [--target mcdf|imports|svg] [--cases 50000] [--seed 1] [--report fuzz-report.json]

``--target imports`` runs ``tests/robustness/test_fuzz_imports.py``'s png-set, KTX2 and OpenEXR
cases (``--cases`` per format), ``--target svg`` its hostile SVG structures (each renders in a
child process: about 0.1 s a case), and prints what was read and rejected.

Runs ``tests/robustness/test_fuzz_reader.py`` (Hypothesis: mutated valid files, structural
mutations with recomputed CRCs, byte-level ones) for ``--cases`` cases; with ``--seed`` a
different reproducible sequence than CI's derandomized one. Prints the cases tried, how many
read and how many were rejected (and with which messages), the slowest case and the largest
traced memory, and any failure Hypothesis found (shrunk to a minimal file). Exit status 1
when a case failed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TEST = ROOT / "tests" / "robustness" / "test_fuzz_reader.py"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=50_000, help="cases to try [50000]")
    parser.add_argument("--seed", type=int, help="random seed [default: CI's derandomized sequence]")
    parser.add_argument("--report", type=Path, help="also write the tallies to this JSON file")
    parser.add_argument("--top", type=int, default=15, help="rejection messages to list [15]")
    parser.add_argument("--target", choices=("mcdf", "imports", "svg"), default="mcdf",
                        help="what to fuzz: the .mcdf reader, the import readers or SVG structure [mcdf]")
    args = parser.parse_args(argv)
    if args.target != "mcdf":
        return fuzz_imports(args)

    report = args.report or Path(tempfile.mkstemp(prefix="mcdf-fuzz-", suffix=".json")[1])
    os.environ["MCDF_FUZZ_CASES"] = str(args.cases)
    os.environ["MCDF_FUZZ_REPORT"] = str(report)
    if args.seed is not None:
        os.environ["MCDF_FUZZ_SEED"] = str(args.seed)
    t0 = time.perf_counter()
    status = pytest.main(["-q", "-p", "no:cacheprovider", "--rootdir", str(ROOT), str(TEST)])
    wall = time.perf_counter() - t0

    if not report.is_file() or not report.stat().st_size:
        print(f"fuzz: no report (pytest exit status {int(status)}); see the failure above", file=sys.stderr)
        return 1
    facts = json.loads(report.read_text())
    print(f"\nfuzz: {facts['cases']} cases ({facts['seed']}) in {wall:.1f} s: {facts['read']} read, "
          f"{facts['rejected']} rejected with McdfFormatError, {facts['failures']} failed")
    print(f"fuzz: slowest case {1000 * facts['max_seconds']:.1f} ms, largest traced memory "
          f"{facts['max_peak_mib']:.2f} MiB")
    print(f"fuzz: {len(facts['rejections'])} distinct rejection messages (digits as N); the commonest:")
    for message, count in list(facts["rejections"].items())[: args.top]:
        print(f"  {count:7d}  {message}")
    if args.report is None:
        report.unlink()
    return 0 if status == 0 and not facts["failures"] else 1


def fuzz_imports(args) -> int:
    """``--target imports|svg``: run test_fuzz_imports.py's cases for that target and print the tallies."""
    report = args.report or Path(tempfile.mkstemp(prefix="mcdf-fuzz-", suffix=".json")[1])
    os.environ["MCDF_FUZZ_REPORT"] = str(report)
    os.environ["MCDF_FUZZ_IMPORT_CASES" if args.target == "imports" else "MCDF_FUZZ_SVG_CASES"] = str(args.cases)
    if args.seed is not None:
        os.environ["MCDF_FUZZ_SEED"] = str(args.seed)
    test = ROOT / "tests" / "robustness" / "test_fuzz_imports.py"
    chosen = "svg" if args.target == "svg" else "png_sets or exr"
    t0 = time.perf_counter()
    status = pytest.main(["-q", "-p", "no:cacheprovider", "--rootdir", str(ROOT), str(test), "-k",
                          f"{chosen} or seed_exports"])
    wall = time.perf_counter() - t0
    if not report.is_file() or not report.stat().st_size:
        print(f"fuzz: no report (pytest exit status {int(status)}); see the failure above", file=sys.stderr)
        return 1
    facts = json.loads(report.read_text())
    print(f"\nfuzz ({args.target}): {wall:.1f} s; " + ", ".join(f"{k}: {v}" for k, v in sorted(facts["tally"].items())))
    print(f"fuzz: {len(facts['rejections'])} distinct rejection messages (digits as N); the commonest:")
    for message, count in list(facts["rejections"].items())[: args.top]:
        print(f"  {count:7d}  {message}")
    if args.report is None:
        report.unlink()
    return 0 if status == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
