"""Every learning.py run of docs/benchmarks.md at a glance: each run's end, round by round (PNG),
and the same as a markdown table.

Reads ``docs/rounds.csv`` (one row per run: the round, what it changed, whether it was kept, its
40-game end at the last checkpoint and, where measured, its 200-game end from final_games.py)
and draws, per fixed player, each run's win rate at its end with the 95% Wilson interval: a
filled marker where 200 games were played, a hollow one where only the checkpoint's 40 were,
the game's target as a dashed line.

    python benchmarks/rounds_plot.py sumo-ants --out docs/figures/rounds_sumo-ants.png --table
    python benchmarks/rounds_plot.py sumo-ants --doc docs/benchmarks.md   # rewrite its table there

``--doc`` replaces the body of the ``<details>`` block whose ``<summary>`` starts with the game's
title ("Sumo Ants, every run (N runs)") with the table and its run count, so the page's table is
always the CSV's, never a hand-pasted copy.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sb3_selfplay.evaluate import wilson_interval  # noqa: E402

ROUNDS_CSV = Path(__file__).resolve().parent.parent / "docs" / "rounds.csv"

#: issue 8's targets within the hour, per game and fixed player
TARGETS = {
    "run-to-goal-ants": {"zero": 0.8},
    "sumo-ants": {"zero": 0.6, "random": 0.7},
}

#: the fixed players each run's end is drawn and tabled against
OPPONENTS = ["zero", "random"]

#: each game's title in the ``<summary>`` of its table in docs/benchmarks.md
TITLES = {"run-to-goal-ants": "Run to Goal Ants", "sumo-ants": "Sumo Ants"}


@dataclass(frozen=True)
class RunEnd:
    """One learning.py run's row of ``rounds.csv``."""

    row: dict[str, str]

    @property
    def game(self) -> str:
        return self.row["game"]

    @property
    def round(self) -> int:
        return int(self.row["round"])

    def end(self, opponent: str) -> tuple[int, int] | None:
        """(wins, games) of the run's end against ``opponent``: the 200-game end where there is
        one, else the last checkpoint's 40 games; None where neither was measured."""
        for games in (200, 40):
            wins = self.row.get(f"{opponent}_w{games}", "")
            if wins != "":
                return int(wins), games
        return None


def read_rounds(path: Path = ROUNDS_CSV) -> list[RunEnd]:
    """The rows of ``rounds.csv``, in file order."""
    with path.open(newline="") as handle:
        return [RunEnd(row) for row in csv.DictReader(handle)]


def _cell(run: RunEnd, opponent: str, games: int) -> str:
    wins = run.row.get(f"{opponent}_w{games}", "")
    if wins == "":
        return ""
    low, high = wilson_interval(int(wins), games)
    return f"{int(wins)}/{games} ({int(wins) / games:.0%}, {low:.0%}-{high:.0%})"


def markdown_table(runs: list[RunEnd], opponents: list[str]) -> str:
    """One line per run: round, run, change, kept, seed, time, timesteps, and its ends (200
    games, then 40)."""
    head = ["round", "run", "change", "kept", "seed", "minutes x workers", "timesteps"]
    for opponent in opponents:
        head += [f"vs {opponent}, 200 games", f"vs {opponent}, 40 games"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run in runs:
        row = run.row
        timesteps = f"{int(row['timesteps']) / 1e6:.2f}M" if row["timesteps"] else ""
        cells = [str(run.round), row["run"], row["change"], row["kept"], row["seed"]]
        cells += [f"{row['minutes']} x {row['workers']}", timesteps]
        for opponent in opponents:
            cells += [_cell(run, opponent, 200), _cell(run, opponent, 40)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def replace_doc_table(doc: str, game: str, table: str, count: int) -> str:
    """``doc`` with the ``<details>`` block of ``game``'s runs holding ``table`` (``count`` runs).

    :raises ValueError: where ``doc`` has no such block, or it is not closed
    """
    lines = doc.split("\n")
    prefix = f"<summary>{TITLES[game]}, every run"
    start = next((i for i, line in enumerate(lines) if line.startswith(prefix)), None)
    if start is None:
        raise ValueError(f"no '{prefix} (N runs)</summary>' line to replace")
    end = next((i for i in range(start, len(lines)) if lines[i] == "</details>"), None)
    if end is None:
        raise ValueError(f"the <details> block of '{prefix}' is not closed by </details>")
    block = [f"{prefix} ({count} runs)</summary>", "", *table.split("\n"), "", "</details>"]
    return "\n".join(lines[:start] + block + lines[end + 1 :])


def plot(runs: list[RunEnd], game: str, opponents: list[str], out: Path) -> None:
    fig, axes = plt.subplots(len(opponents), 1, figsize=(11, 3.4 * len(opponents)), sharex=True)
    axes = [axes] if len(opponents) == 1 else list(axes)
    per_round: dict[int, int] = {}
    offsets = []
    for run in runs:  # runs of one round side by side, not on top of each other
        offsets.append(per_round.get(run.round, 0))
        per_round[run.round] = offsets[-1] + 1
    for ax, opponent in zip(axes, opponents, strict=True):
        for run, offset in zip(runs, offsets, strict=True):
            end = run.end(opponent)
            if end is None:
                continue
            wins, games = end
            low, high = wilson_interval(wins, games)
            x = run.round + 0.25 * (offset - (per_round[run.round] - 1) / 2)
            colour = "tab:green" if run.row["kept"] in ("yes", "preset") else "tab:grey"
            ax.errorbar(
                x,
                wins / games,
                yerr=[[wins / games - low], [high - wins / games]],
                fmt="o",
                color=colour,
                mfc=colour if games == 200 else "white",
                ms=5,
                capsize=2,
            )
        target = TARGETS.get(game, {}).get(opponent)
        if target is not None:
            ax.axhline(target, ls="--", color="tab:red", lw=1)
            ax.text(0.2, target + 0.02, f"target {target:.0%}", color="tab:red", fontsize=8)
        ax.set_ylabel(f"wins vs {opponent}")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_title(
        f"{game}: each run's end (filled: 200 games, hollow: the last checkpoint's 40; "
        "green: the preset or kept, grey: not kept; 95% Wilson intervals)",
        fontsize=9,
    )
    axes[-1].set_xlabel("round (docs/benchmarks.md)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("game", choices=sorted(TARGETS))
    parser.add_argument("--csv", type=Path, default=ROUNDS_CSV)
    parser.add_argument("--out", type=Path, help="PNG to write")
    parser.add_argument("--table", action="store_true", help="print the markdown table")
    parser.add_argument("--doc", type=Path, help="markdown file whose table of the runs to rewrite")
    args = parser.parse_args()
    runs = [run for run in read_rounds(args.csv) if run.game == args.game]
    if not runs:
        parser.error(f"no rows for {args.game!r} in {args.csv}")
    if args.out is not None:
        plot(runs, args.game, OPPONENTS, args.out)
        print(f"wrote {args.out}")
    table = markdown_table(runs, OPPONENTS)
    if args.table:
        print(table)
    if args.doc is not None:
        text = args.doc.read_text()
        try:
            new = replace_doc_table(text, args.game, table, len(runs))
        except ValueError as error:
            parser.error(f"{args.doc}: {error}")
        args.doc.write_text(new)
        print(f"wrote {len(runs)} runs' table into {args.doc}")


if __name__ == "__main__":
    main()
