"""Plot what a training run logged, per policy, against its timesteps (PNG).

Reads each member's ``logs/<member>/progress.jsonl`` of one or more run folders (the trainer's
run folder; ``learning.py --out DIR`` keeps it in ``DIR/run``) and draws one line per member
and run for ``--key`` (default ``selfplay/win_rate_vs_zero``, the share of the latest 100
episodes against ``zero`` that the policy won); ``--also`` adds keys on a second axis (a
schedule, e.g. ``selfplay/fixed_share_zero`` or ``selfplay/randomization``).

    python benchmarks/training_log_plot.py runs/a/run runs/b/run --label a --label b \
        --also selfplay/randomization --out docs/figures/training_log.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def member_logs(run: Path) -> dict[str, list[dict]]:
    """Member name -> the rows of its progress log, in the order written."""
    logs = {}
    for path in sorted((run / "logs").glob("*/progress.jsonl")):
        logs[path.parent.name] = [json.loads(line) for line in path.read_text().splitlines()]
    if not logs:
        raise SystemExit(f"no logs/<member>/progress.jsonl under {run}")
    return logs


def series(rows: list[dict], key: str) -> tuple[list[float], list[float]]:
    """(timesteps, values) of the rows that logged ``key``."""
    points = [(row["time/total_timesteps"], row[key]) for row in rows if key in row]
    return [t for t, _ in points], [v for _, v in points]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument("--label", action="append", default=[], help="one per run, in order")
    parser.add_argument("--key", default="selfplay/win_rate_vs_zero")
    parser.add_argument("--also", action="append", default=[], help="keys on a second axis")
    parser.add_argument("--title", default="")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    labels = args.label or [run.parent.name for run in args.runs]
    if len(labels) != len(args.runs):
        parser.error("give one --label per run")
    fig, ax = plt.subplots(figsize=(9, 4.8))
    other = ax.twinx() if args.also else None
    styles = ["-", "--", "-.", ":"]
    for index, (run, label) in enumerate(zip(args.runs, labels, strict=True)):
        logs = member_logs(run)
        for member, rows in logs.items():
            t, v = series(rows, args.key)
            ax.plot([x / 1e6 for x in t], v, styles[index % 4], label=f"{label}: {member}")
        if other is not None:
            rows = next(iter(logs.values()))  # the schedules are the same for every member
            for key in args.also:
                t, v = series(rows, key)
                if not t:  # a run without that schedule
                    continue
                name = f"{key.split('/')[-1]} ({label})"
                other.plot(
                    [x / 1e6 for x in t], v, styles[index % 4], color="grey", alpha=0.6, label=name
                )
    ax.set_xlabel("timesteps per policy (M)")
    ax.set_ylabel(args.key)
    ax.set_ylim(-0.02, 1.02)
    if other is not None:
        other.set_ylabel("schedules (grey)")
        other.set_ylim(-0.02, 1.02)
    # one legend for both axes: the schedules' names would overlap as labels at the lines' ends
    handles, names = ax.get_legend_handles_labels()
    if other is not None:
        more = other.get_legend_handles_labels()
        handles, names = handles + more[0], names + more[1]
    ax.legend(handles, names, fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    ax.set_title(args.title)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
