"""Performance benchmark of pinfivebar against MuJoCo's native rollout and other baselines.

Run from the repository root::

    python benchmarks/run.py            # full run, under about 3 minutes here
    python benchmarks/run.py --quick    # fewer repeats and smaller scaling runs, < 1 min

It prints markdown tables, writes them to ``benchmarks/results.md`` and draws the scaling
figure ``benchmarks/scaling.png``. What is timed and what each column means is in
``benchmarks/README.md``; the parts are:

- :mod:`scenarios`: the robots, reaches and control laws, per backend;
- :mod:`side_by_side`: one reach on every engine, timed interleaved, scored against DOP853
  (:mod:`baselines`, :mod:`mjcf_bench`);
- :mod:`overhead`: what ``simulate`` spends outside the backend's integration call;
- :mod:`scaling`: duration, batch size and the 100-run gain sweep (:mod:`figure`);
- :mod:`per_call`: Robot's dynamics per call and the pieces of one step;
- :mod:`report`: the markdown.

Every pinfivebar row is run once per backend, each robot loaded with
``pinfivebar.load_robot(..., backend="compiled")`` or ``backend="python"``. A backend that
this installation cannot run (``"compiled"`` missing from
``pinfivebar.available_backends()``, or ``load_robot`` refusing it with a
``pinfivebar.BackendError``) is reported on stderr and in the results, and its rows are
skipped; the Python backend is always there.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # running as a script puts it there already
    sys.path.insert(0, str(HERE))

from figure import scaling_figure  # noqa: E402
from overhead import bench_overhead, profile_text  # noqa: E402
from per_call import bench_calls, bench_pieces  # noqa: E402
from report import machine_info, report  # noqa: E402
from scaling import bench_batches, bench_durations, bench_sweep  # noqa: E402
from scenarios import BACKENDS, Backends, tutorial_scenario, vertical_scenario  # noqa: E402
from side_by_side import bench_scenario  # noqa: E402

#: Threads of the batched runs, both engines (the machine's two cores).
THREADS = 2


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the tables and write them to ``--output``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="3 repeats, shorter per-call timing, durations to 10 s and "
                             "batches to 100 runs (< 1 min)")
    parser.add_argument("--output", type=Path, default=HERE / "results.md",
                        help="markdown file to write (default: benchmarks/results.md)")
    parser.add_argument("--figure", type=Path, default=HERE / "scaling.png",
                        help="scaling figure to write (default: benchmarks/scaling.png)")
    parser.add_argument("--threads", type=int, default=THREADS,
                        help=f"threads of the batched runs, both engines (default {THREADS})")
    parser.add_argument("--profile", action="store_true",
                        help="only write pyinstrument profiles to benchmarks/profile.txt")
    parser.add_argument("--backends", default=",".join(BACKENDS),
                        help="comma-separated pinfivebar backends to benchmark (default: "
                             f"{','.join(BACKENDS)}; python is always needed)")
    args = parser.parse_args(argv)
    wanted = tuple(name.strip() for name in args.backends.split(",") if name.strip())
    unknown = sorted(set(wanted) - set(BACKENDS))
    if unknown or "python" not in wanted:
        parser.error(f"--backends must list python and any of {list(BACKENDS)}, "
                     f"got {args.backends!r}")
    if args.threads < 1:
        parser.error(f"--threads must be >= 1, got {args.threads}")
    backends = Backends(tuple(name for name in BACKENDS if name in wanted))
    for name in BACKENDS:
        if name not in wanted:
            backends.skip(name, f"not asked for (--backends {args.backends})")
    if args.profile:
        text = profile_text(tutorial_scenario(backends))
        (HERE / "profile.txt").write_text(text, encoding="utf-8")
        print(text)
        return 0
    quick = args.quick
    args.repeats = 3 if quick else 11
    args.calls = 300 if quick else 2000
    args.call_repeats = 3 if quick else 5
    durations = (1.0, 2.0, 10.0) if quick else (1.0, 2.0, 10.0, 60.0)
    sizes = (1, 10, 100) if quick else (1, 10, 100, 1000)
    start = time.perf_counter()
    loads = [("start", os.getloadavg())]
    info = machine_info()
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tutorial = tutorial_scenario(backends)
        vertical = vertical_scenario(Path(tmp), backends)
        if "compiled" in backends.skipped:  # skipped on the second robot only: on both
            tutorial.robots.pop("compiled", None)
        results["scenarios"] = [bench_scenario(tutorial, args.repeats),
                                bench_scenario(vertical, args.repeats)]
    loads.append(("after the side-by-side tables", os.getloadavg()))
    info["pinfivebar backends"] = backends.summary()
    results["overhead"] = bench_overhead(tutorial, 5 if quick else 21)
    results["sweep"] = bench_sweep(tutorial, args.threads, 1 if quick else 3,
                                   details=not quick)
    loads.append(("after the sweep", os.getloadavg()))
    results["durations"] = bench_durations(
        tutorial, durations, lambda d: 1 if quick or d > 10.0 else 3)
    results["batches"] = bench_batches(
        tutorial, sizes, args.threads, lambda n: 1 if quick or n > 100 else 3,
        warm=lambda n: n <= 10)
    loads.append(("after the scaling runs", os.getloadavg()))
    results["calls"] = bench_calls(tutorial, args.calls, args.call_repeats)
    results["pieces"] = bench_pieces(tutorial, results["scenarios"][0]["mujoco"],
                                     5 * args.calls, args.call_repeats)
    figure = scaling_figure(results["durations"], results["batches"], args.threads,
                            tutorial.default_backend, args.figure)
    try:
        results["figure"] = os.path.relpath(figure, args.output.resolve().parent)
    except ValueError:  # another drive
        results["figure"] = str(figure)
    loads.append(("end", os.getloadavg()))
    text = report(info, loads, results, args, time.perf_counter() - start, backends.skipped)
    print(text)
    args.output.write_text(text, encoding="utf-8")
    print(f"written to {args.output} and {figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
