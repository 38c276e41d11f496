"""Start-up time of the command line, against ``python -c "import numpy"`` measured in the same run.

    python benchmarks/startup.py [--repeats 15]

Prints the median wall time of each command and its ratio to importing numpy (issue 16's
target: ``mcdf --version`` and ``mcdf --help`` at most 1.5x).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

COMMANDS = {
    'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
    "mcdf --version": [sys.executable, "-m", "mcdf.cli", "--version"],
    "mcdf --help": [sys.executable, "-m", "mcdf.cli", "--help"],
    "mcdf encode --help": [sys.executable, "-m", "mcdf.cli", "encode", "--help"],
    "mcdf pipeline run --help": [sys.executable, "-m", "mcdf.cli", "pipeline", "run", "--help"],
    'python -c "import mcdf.api"': [sys.executable, "-c", "import mcdf.api"],
}


def median_s(argv: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args(argv)
    times = {}
    for _ in range(2):  # interleaved rounds: a busy machine slows every command alike
        for name, command in COMMANDS.items():
            times.setdefault(name, []).append(median_s(command, args.repeats))
    reference = min(times['python -c "import numpy"'])
    print(f"{'command':28} {'median s':>9} {'x numpy':>8}")
    for name, values in times.items():
        value = min(values)
        print(f"{name:28} {value:9.3f} {value / reference:8.2f}")


if __name__ == "__main__":
    main()
