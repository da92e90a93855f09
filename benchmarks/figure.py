"""The scaling figure: run time against simulated duration and against batch size.

Drawn from the rows of :func:`scaling.bench_durations` and :func:`scaling.bench_batches`
(matplotlib is imported here only, headless).
"""

from __future__ import annotations

from pathlib import Path


def scaling_figure(durations: list[dict], batches: list[dict], threads: int, backend: str,
                   path: Path) -> Path:
    """Write the two log-log panels to ``path`` (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    d = [row["duration"] for row in durations]
    left.loglog(d, [row["simulate"] for row in durations], "o-", color="C0",
                label=f"pinfivebar simulate, PD ({backend})")
    left.loglog(d, [row["feedforward"] for row in durations], "s--", color="C0",
                label=f"pinfivebar simulate, feedforward ({backend})")
    left.loglog(d, [row["rollout"] for row in durations], "^-", color="C3",
                label="MuJoCo rollout, PD in the model")
    left.set_xlabel("simulated duration [s] (dt = 1 ms)")
    left.set_ylabel("wall time of one run [s]")
    left.set_title("One run against its duration (tutorial reach)")
    n = [row["size"] for row in batches]
    right.loglog(n, [row["simulate_batch"] for row in batches], "o-", color="C0",
                 label=f"pinfivebar simulate_batch, PD, {threads} threads ({backend})")
    right.loglog(n, [row["rollout"] for row in batches], "^-", color="C3",
                 label=f"MuJoCo rollout, PD in the model, nthread = {threads}")
    right.set_xlabel("batch size [runs of 2 s]")
    right.set_ylabel("wall time of the batch [s]")
    right.set_title("A batch of PD runs over the gain K")
    plain = FuncFormatter(lambda value, _: f"{value:g}")
    for ax in (left, right):
        ax.xaxis.set_major_formatter(plain)
        ax.yaxis.set_major_formatter(plain)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    few = ([f"{row['duration']:g} s" for row in durations if row["repeats"] == 1]
           + [f"{row['size']} runs" for row in batches if row["repeats"] == 1])
    most = max(row["repeats"] for row in durations + batches)
    if most == 1:
        note = "one timed run per point (--quick)"
    else:
        note = (f"medians of {most} interleaved runs"
                + (f" (one run at {', '.join(few)})" if few else ""))
    fig.suptitle(f"Wall time on a shared 2-core machine; {note}", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
