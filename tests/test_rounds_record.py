"""``docs/rounds.csv``, the record behind benchmarks.md's round-by-round tables and figures: each
run's games add up, and ``benchmarks/rounds_plot.py`` reads it into tables and a PNG."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent
OPPONENTS = ("zero", "random", "released")


@pytest.fixture(scope="module")
def rounds_plot(load_benchmark) -> ModuleType:
    return load_benchmark("rounds_plot")


@pytest.fixture(scope="module")
def rows() -> list[dict[str, str]]:
    with (ROOT / "docs" / "rounds.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_every_run_names_its_game_round_and_verdict(rows: list[dict[str, str]]) -> None:
    assert rows
    for row in rows:
        assert row["game"] in ("run-to-goal-ants", "sumo-ants"), row
        assert int(row["round"]) >= 1, row
        assert row["run"].strip() and row["change"].strip(), row
        assert row["kept"] in ("yes", "no", "preset", ""), row


@pytest.mark.parametrize("games", [40, 200])
def test_each_end_adds_up_to_its_games(rows: list[dict[str, str]], games: int) -> None:
    for row in rows:
        for opponent in OPPONENTS:
            cells = [row.get(f"{opponent}_{kind}{games}", "") for kind in "wdl"]
            if all(cells):
                assert sum(int(c) for c in cells) == games, (row["round"], row["run"], opponent)
            elif cells[0]:
                assert 0 <= int(cells[0]) <= games, (row["round"], row["run"], opponent)
            else:
                assert not any(cells), (row["round"], row["run"], opponent)


def test_a_run_has_its_checkpoint_end_against_zero(rows: list[dict[str, str]]) -> None:
    for row in rows:
        assert row["zero_w40"] != "", (row["round"], row["run"])


def test_ends_prefer_the_200_games(rounds_plot: ModuleType) -> None:
    runs = rounds_plot.read_rounds()
    with_200 = [run for run in runs if run.row["zero_w200"] != ""]
    only_40 = [run for run in runs if run.row["zero_w200"] == ""]
    assert with_200 and only_40
    assert with_200[0].end("zero") == (int(with_200[0].row["zero_w200"]), 200)
    assert only_40[0].end("zero") == (int(only_40[0].row["zero_w40"]), 40)


def test_table_and_plot(rounds_plot: ModuleType, tmp_path: Path) -> None:
    runs = [run for run in rounds_plot.read_rounds() if run.game == "sumo-ants"]
    table = rounds_plot.markdown_table(runs, ["zero", "random"])
    lines = table.splitlines()
    assert len(lines) == len(runs) + 2
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    out = tmp_path / "rounds.png"
    rounds_plot.plot(runs, "sumo-ants", ["zero", "random"], out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_row_names_its_runs_table_in_benchmarks_md(rows: list[dict[str, str]]) -> None:
    headings = [
        line.removeprefix("#### ")
        for line in (ROOT / "docs" / "benchmarks.md").read_text().splitlines()
        if line.startswith("#### ")
    ]
    env_ids = {"sumo-ants": "SumoAnts-v0", "run-to-goal-ants": "RunToGoalAnts-v0"}
    for row in rows:
        assert headings.count(row["table"]) == 1, (row["round"], row["table"])
        assert row["table"].startswith(env_ids[row["game"]]), (row["round"], row["table"])
        named = re.findall(r"\bround (\d+)\b", row["table"])  # the first round's name none
        assert named[:1] in ([], [row["round"]]), (row["round"], row["table"])


@pytest.mark.parametrize("game", ["sumo-ants", "run-to-goal-ants"])
def test_benchmarks_md_tables_are_the_csvs(rounds_plot: ModuleType, game: str) -> None:
    """The page's every-run table is rounds.csv's: rewriting it changes nothing."""
    doc = (ROOT / "docs" / "benchmarks.md").read_text()
    runs = [run for run in rounds_plot.read_rounds() if run.game == game]
    table = rounds_plot.markdown_table(runs, rounds_plot.OPPONENTS)
    assert rounds_plot.replace_doc_table(doc, game, table, len(runs)) == doc


def test_replace_doc_table_rewrites_only_its_block(rounds_plot: ModuleType) -> None:
    doc = "\n".join(
        [
            "intro",
            "<details>",
            "<summary>Sumo Ants, every run (1 runs)</summary>",
            "",
            "| old |",
            "",
            "</details>",
            "<details>",
            "<summary>Run to Goal Ants, every run (1 runs)</summary>",
            "| keep |",
            "</details>",
            "outro",
        ]
    )
    new = rounds_plot.replace_doc_table(doc, "sumo-ants", "| a |\n| b |", 2)
    assert "<summary>Sumo Ants, every run (2 runs)</summary>" in new
    assert "| old |" not in new and "| a |\n| b |" in new
    assert "| keep |" in new and new.startswith("intro\n") and new.endswith("\noutro")
    sumo_only = doc.split("<details>\n<summary>Run to Goal")[0]
    with pytest.raises(ValueError, match="Run to Goal Ants, every run"):
        rounds_plot.replace_doc_table(sumo_only, "run-to-goal-ants", "| a |", 1)
    unclosed = doc.rsplit("</details>", 1)[0]
    with pytest.raises(ValueError, match="not closed"):
        rounds_plot.replace_doc_table(unclosed, "run-to-goal-ants", "| a |", 1)
