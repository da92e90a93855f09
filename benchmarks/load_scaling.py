"""Loading time of a URDF with one big comment: pinfivebar against Pinocchio alone.

A valid URDF made large by one comment (the DexTAR five-bar after ``--megabytes`` MiB of
1 KiB comment lines) is loaded three ways, each timed best of ``--repeats``:

- ``pinfivebar.load_robot(path)``: the text checks of :mod:`pinfivebar.io.validation`
  (one linear pass), Pinocchio's parse, the inertia checks and the robot's construction;
- ``pin.buildModelFromUrdf(path)``: Pinocchio's own parse of the file;
- ``pin.buildModelFromXML(text)``: Pinocchio's parse of the text already in memory.

It prints the times and the ratios of the first to the other two. The target of issue
11 is ``load_robot <= 3 x buildModelFromUrdf`` (a quadratic XML pre-check used to take
758 s on 300 MB where Pinocchio took 1.8 s). With ``--sizes`` it also prints the time
per MiB at several sizes: linear loading keeps it flat.

Run from the repository root::

    python benchmarks/load_scaling.py                 # 100 MiB, about 10 s
    python benchmarks/load_scaling.py --megabytes 300
    python benchmarks/load_scaling.py --sizes 10 40 160
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pinocchio as pin

import pinfivebar
from pinfivebar import FiveBarGeometry


def write_commented_urdf(path: Path, megabytes: int) -> Path:
    """The DexTAR URDF and sidecar, with a comment of ``megabytes`` MiB before <robot>."""
    geometry = FiveBarGeometry.dextar()
    head, tail = geometry.urdf_string().split("<robot", 1)
    line = "x" * 1023 + "\n"
    with open(path, "w", encoding="utf-8") as f:
        f.write(head + "<!-- ")
        for _ in range(megabytes):
            f.write(line * 1024)
        f.write(" -->\n<robot" + tail)
    path.with_suffix(".yaml").write_text(geometry.sidecar_string(), encoding="utf-8")
    return path


def best_time(call, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def measure(path: Path, repeats: int, backend: str) -> dict[str, float]:
    """Times [s] of the three ways to load ``path``."""
    text = path.read_text(encoding="utf-8")
    return {
        "load_robot": best_time(lambda: pinfivebar.load_robot(path, backend=backend), repeats),
        "buildModelFromUrdf": best_time(lambda: pin.buildModelFromUrdf(str(path)), repeats),
        "buildModelFromXML": best_time(lambda: pin.buildModelFromXML(text), repeats),
    }


def main(argv: list[str] | None = None) -> None:
    """Print the loading times and their ratios (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=int, default=100, help="comment size [MiB]")
    parser.add_argument("--sizes", type=int, nargs="+", default=None,
                        help="also time load_robot at these comment sizes [MiB]")
    parser.add_argument("--repeats", type=int, default=3, help="runs per timing (best kept)")
    parser.add_argument("--backend", default="python", choices=pinfivebar.available_backends(),
                        help="backend of the loaded robot")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        path = write_commented_urdf(Path(folder) / "commented.urdf", args.megabytes)
        size = path.stat().st_size / 2**20
        times = measure(path, args.repeats, args.backend)
        print(f"URDF with one comment: {size:.1f} MiB, best of {args.repeats} runs")
        print("| call | time [s] | load_robot / call |")
        print("|---|---:|---:|")
        for name, seconds in times.items():
            print(f"| {name} | {seconds:.3f} | {times['load_robot'] / seconds:.2f} |")
        if args.sizes:
            print("\n| comment [MiB] | load_robot [s] | [ms/MiB] |")
            print("|---:|---:|---:|")
            for megabytes in args.sizes:
                path = write_commented_urdf(Path(folder) / f"c{megabytes}.urdf", megabytes)
                seconds = best_time(lambda p=path: pinfivebar.load_robot(p, backend=args.backend),
                                    args.repeats)
                print(f"| {megabytes} | {seconds:.3f} | {1e3 * seconds / megabytes:.2f} |")
                path.unlink()


if __name__ == "__main__":
    main()
