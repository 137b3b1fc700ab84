"""Tests for :mod:`sb3_selfplay.evaluate`: intervals, matches, cross-play, ratings, plots.

Matches are played in real games whose outcome is forced (a short time limit, or a rule that
makes seat 0 win), so that counts are exact.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from sb3_selfplay.envs import GameResult, RunToGoalGame, SumoGame

from sb3_selfplay.evaluate import (
    CrossPlayResult,
    MatchResult,
    cross_play,
    fit_elo,
    play_match,
    plot_cross_play,
    wilson_interval,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class ScriptedPlayer:
    """Plays a constant action and records, per episode, which side of the field it started on.

    In Run to Goal, seat 0 starts at x = -1 and seat 1 at x = +1, and the first observation
    entry is the player's own x, so the recorded sides reveal its seats.
    """

    def __init__(self, name: str = "scripted", value: float = 0.5, action_dim: int = 8) -> None:
        self.name = name
        self.action = np.full(action_dim, value, dtype=np.float32)
        self.resets = 0
        self.starts: list[float] = []
        self._first = True

    def reset(self) -> None:
        self.resets += 1
        self._first = True

    def act(self, observation: np.ndarray) -> np.ndarray:
        if self._first:
            self.starts.append(float(observation[0]))
            self._first = False
        return self.action.copy()

    def seats(self) -> list[int]:
        """Seat of each episode, from the starting x."""
        return [0 if x < 0 else 1 for x in self.starts]


class SeatZeroWins(RunToGoalGame):
    """Run to Goal Ants where seat 0 wins after ``decide_at`` steps, whatever happens."""

    def __init__(self, decide_at: int = 3, **kwargs) -> None:
        self.decide_at = decide_at
        super().__init__(body="ant", **kwargs)

    def _judge(self) -> GameResult | None:
        if self.steps >= self.decide_at:
            return GameResult(("win", "loss"), (1000.0, -1000.0), "seat 0 always wins")
        return None


# ------------------------------------------------------------------------ wilson_interval
@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.27754),  # classic table values of the 95% Wilson interval
        (5, 10, 0.23659, 0.76341),
        (10, 10, 0.72246, 1.0),
        (1, 1, 0.20654, 1.0),
        (50, 100, 0.40383, 0.59617),
    ],
)
def test_wilson_interval_known_values(successes, n, low, high):
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(low, abs=1e-5)
    assert hi == pytest.approx(high, abs=1e-5)


@pytest.mark.parametrize(("successes", "n", "z"), [(37, 100, 1.96), (3, 7, 2.5758), (0, 1, 1.0)])
def test_wilson_interval_matches_direct_formula(successes, n, z):
    p = successes / n
    centre = (successes + z**2 / 2) / (n + z**2)
    half = z * math.sqrt(n * p * (1 - p) + z**2 / 4) / (n + z**2)
    lo, hi = wilson_interval(successes, n, z=z)
    assert lo == pytest.approx(max(0.0, centre - half), abs=1e-12)
    assert hi == pytest.approx(min(1.0, centre + half), abs=1e-12)
    assert 0.0 <= lo <= p <= hi <= 1.0


def test_wilson_interval_without_games_is_uninformative():
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_match_result_summary():
    result = MatchResult(wins=5, draws=3, losses=2)
    assert result.n == 10
    assert result.win_rate == 0.5
    assert result.win_interval == wilson_interval(5, 10)
    text = str(result)
    assert "10 games: 5 won, 3 drawn, 2 lost" in text
    assert "95% CI 23.7%-76.3%" in text
    assert math.isnan(MatchResult().win_rate)


def test_end_reasons_add_up_with_the_games():
    first = MatchResult(wins=1, draws=1, end_reasons=Counter({"time limit": 1, "agent1 out": 1}))
    second = MatchResult(losses=1, end_reasons=Counter({"agent0 out": 1}))
    assert (first + second).end_reasons == {"time limit": 1, "agent1 out": 1, "agent0 out": 1}


def test_match_results_add_up_as_one_match():
    first = MatchResult(wins=2, draws=1, losses=0, episode_lengths=[10, 20, 30])
    second = MatchResult(wins=1, draws=0, losses=3, episode_lengths=[5, 6, 7, 8])
    both = first + second
    assert (both.wins, both.draws, both.losses, both.n) == (3, 1, 3, 7)
    assert both.episode_lengths == [10, 20, 30, 5, 6, 7, 8]
    assert both.end_reasons == {}
    assert both.win_interval == wilson_interval(3, 7)
    # the parts are left as they were, and an empty result is the sum's start
    assert (first.n, second.n) == (3, 4) and first.episode_lengths == [10, 20, 30]
    assert sum([first, second], MatchResult()) == both


# ---------------------------------------------------------------------------- play_match
def test_time_limit_gives_only_draws():
    a, b = ScriptedPlayer("a"), ScriptedPlayer("b", value=-0.5)
    result = play_match("run-to-goal-ants", a, b, n_games=4, game_kwargs={"max_steps": 5})
    assert (result.wins, result.draws, result.losses) == (0, 4, 0)
    assert result.episode_lengths == [5, 5, 5, 5]
    assert a.resets == b.resets == 4
    assert a.seats() == [0, 1, 0, 1]  # seats alternate, A starts on seat 0
    assert b.seats() == [1, 0, 1, 0]


def test_time_limit_draws_in_sumo_with_builtin_players():
    result = play_match("sumo-ants", "random", "zero", n_games=3, game_kwargs={"max_steps": 5})
    assert (result.wins, result.draws, result.losses) == (0, 3, 0)
    assert result.episode_lengths == [5, 5, 5]
    assert result.end_reasons == {"time limit": 3}


@pytest.mark.parametrize(
    ("seat_a", "expected", "seats"),
    [
        ("alternate", (3, 0, 2), [0, 1, 0, 1, 0]),
        (0, (5, 0, 0), [0] * 5),
        (1, (0, 0, 5), [1] * 5),
    ],
)
def test_outcomes_are_counted_from_a_seat(seat_a, expected, seats):
    a, b = ScriptedPlayer("a"), ScriptedPlayer("b")
    result = play_match(SeatZeroWins(decide_at=3), a, b, n_games=5, seat_a=seat_a)
    assert (result.wins, result.draws, result.losses) == expected
    assert result.episode_lengths == [3] * 5
    assert a.seats() == seats
    assert b.seats() == [1 - s for s in seats]


def test_a_seat_specific_pair_plays_each_seat_with_its_own_policy():
    first, second, other = ScriptedPlayer("a0"), ScriptedPlayer("a1"), ScriptedPlayer("b")
    result = play_match(SeatZeroWins(decide_at=3), {0: first, 1: second}, other, n_games=4)
    assert (result.wins, result.losses) == (2, 2)  # a wins from seat 0, loses from seat 1
    assert first.seats() == [0, 0] and second.seats() == [1, 1]
    assert other.seats() == [1, 0, 1, 0]
    with pytest.raises(ValueError, match="none for seat 1"):
        play_match(SeatZeroWins(), {0: first}, other, n_games=2)


def test_play_match_is_reproducible_with_random_players():
    kwargs = dict(n_games=2, seed=3, game_kwargs={"max_steps": 30})
    first = play_match("sumo-ants", "random", "random", **kwargs)
    second = play_match("sumo-ants", "random", "random", **kwargs)
    assert first == second


def test_asymmetric_game_needs_an_explicit_seat():
    with pytest.raises(ValueError, match="asymmetric"):
        play_match(
            "kick-and-defend",
            "random",
            "zero",
            n_games=2,
            seat_a="alternate",
            game_kwargs={"max_steps": 2},
        )
    result = play_match(
        "kick-and-defend", "random", "zero", n_games=2, seat_a=0, game_kwargs={"max_steps": 2}
    )
    assert result.n == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(seat_a=2), "seat_a must be 0, 1 or 'alternate'"),
        (dict(n_games=0), "n_games must be >= 1"),
    ],
)
def test_play_match_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        play_match("sumo-ants", "random", "zero", game_kwargs={"max_steps": 2}, **kwargs)


def test_play_match_rejects_unknown_game():
    with pytest.raises(ValueError, match="unknown game 'chess'"):
        play_match("chess", "random", "zero")


# ------------------------------------------------------------------------------- fit_elo
def _mirror(wins: np.ndarray, games: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A one-sided matrix (no draws) in the mirrored form of symmetric cross-play."""
    losses = games - wins
    return wins + losses.T, games + games.T


def test_fit_elo_orders_a_chain_of_players():
    # A beats B 90%, B beats C 90%, A beats C 99% (mirrored, as cross_play fills it)
    wins = np.array([[0, 90, 99], [10, 0, 90], [1, 10, 0]], dtype=float)
    games = np.where(np.eye(3, dtype=bool), 0.0, 100.0)
    ratings = fit_elo(["A", "B", "C"], wins, np.zeros((3, 3)), games)
    assert ratings["A"] > ratings["B"] > ratings["C"]
    assert np.mean(list(ratings.values())) == pytest.approx(1000.0)
    # 90% is about 380 Elo points
    assert ratings["A"] - ratings["B"] == pytest.approx(400 * math.log10(9), abs=60)
    assert ratings["B"] - ratings["C"] == pytest.approx(400 * math.log10(9), abs=60)


def test_fit_elo_is_finite_for_players_that_win_everything():
    wins = np.array([[0, 20, 20], [0, 0, 20], [0, 0, 0]], dtype=float)
    wins, games = _mirror(wins, np.triu(np.full((3, 3), 20.0), 1))
    ratings = fit_elo(["A", "B", "C"], wins, np.zeros((3, 3)), games)
    assert all(math.isfinite(r) for r in ratings.values())
    assert ratings["A"] > ratings["B"] > ratings["C"]


def test_fit_elo_draws_count_half_and_equal_players_tie():
    games = np.array([[0, 10], [10, 0]], dtype=float)
    draws = games.copy()
    ratings = fit_elo(["A", "B"], np.zeros((2, 2)), draws, games)
    assert ratings["A"] == pytest.approx(1000.0)
    assert ratings["B"] == pytest.approx(1000.0)


def test_fit_elo_uses_rows_and_columns_of_a_one_sided_matrix():
    # asymmetric cross-play: cell (i, j) are games of i on seat 0 against j on seat 1 only
    wins = np.array([[0, 9, 5], [3, 0, 8], [1, 2, 0]], dtype=float)
    games = np.where(np.eye(3, dtype=bool), 0.0, 10.0)
    names = ["A", "B", "C"]
    one_sided = fit_elo(names, wins, np.zeros((3, 3)), games, prior_games=0.0)
    mirrored_wins, mirrored_games = _mirror(wins, games)
    mirrored = fit_elo(names, mirrored_wins, np.zeros((3, 3)), mirrored_games, prior_games=0.0)
    for name in names:
        assert one_sided[name] == pytest.approx(mirrored[name], abs=1e-6)
    # as row and as column together: A won 30 of its 40 games, B 20, C 10
    assert mirrored["A"] > mirrored["B"] > mirrored["C"]


# ---------------------------------------------------------------------------- cross_play
def _check_symmetric_bookkeeping(result: CrossPlayResult, n_games: int) -> None:
    k = len(result.names)
    np.testing.assert_array_equal(result.games, result.games.T)
    np.testing.assert_array_equal(result.draws, result.draws.T)
    for i in range(k):
        assert result.games[i, i] == 0
        for j in range(k):
            if i != j:
                assert result.games[i, j] == n_games
                assert (
                    result.wins[i, j] + result.draws[i, j] + result.wins[j, i] == result.games[i, j]
                )


def test_cross_play_bookkeeping_with_forced_outcomes():
    players = {"random": "random", "zero": "zero", "scripted": ScriptedPlayer()}
    result = cross_play(SeatZeroWins(decide_at=2), players, n_games=3, progress=False)
    assert result.names == ["random", "zero", "scripted"]
    _check_symmetric_bookkeeping(result, 3)
    # the row player takes seat 0 in games 0 and 2 of each pair, and seat 0 always wins
    upper = np.triu(np.ones((3, 3), dtype=bool), 1)
    assert (result.wins[upper] == 2).all()
    assert (result.wins[upper.T] == 1).all()
    assert (result.draws == 0).all()
    rates = result.win_rates
    assert np.isnan(np.diag(rates)).all()
    assert rates[0, 1] == pytest.approx(2 / 3)
    ratings = result.ratings()
    assert set(ratings) == set(players)
    assert all(math.isfinite(r) for r in ratings.values())


def test_cross_play_time_limit_draws_by_name():
    players = {"random": "random", "zero": "zero", "scripted": ScriptedPlayer()}
    result = cross_play(
        "run-to-goal-ants", players, n_games=2, progress=False, game_kwargs={"max_steps": 4}
    )
    _check_symmetric_bookkeeping(result, 2)
    assert (result.wins == 0).all()
    assert result.draws.sum() == 2 * 3 * 2  # 3 pairs, 2 games, counted from both sides
    assert result.ratings() == pytest.approx({name: 1000.0 for name in players})


def test_cross_play_asymmetric_plays_every_ordered_pair():
    players = {"random": "random", "zero": "zero"}
    result = cross_play(
        "kick-and-defend", players, n_games=2, progress=False, game_kwargs={"max_steps": 2}
    )
    np.testing.assert_array_equal(result.games, [[0, 2], [2, 0]])
    assert (result.wins + result.draws <= result.games).all()


def test_cross_play_needs_two_players():
    with pytest.raises(ValueError, match="at least two players"):
        cross_play("sumo-ants", {"random": "random"}, progress=False)


def test_sumo_game_instance_is_accepted():
    result = play_match(SumoGame(body="ant", max_steps=3), "zero", "zero", n_games=2)
    assert result.draws == 2


# ------------------------------------------------------------------------ plot_cross_play
def test_plot_cross_play_writes_a_png(tmp_path):
    names = ["a", "b", "c"]
    wins = np.array([[0, 3, 1], [1, 0, 2], [3, 2, 0]], dtype=float)
    games = np.where(np.eye(3, dtype=bool), 0.0, 4.0)
    result = CrossPlayResult(names, wins, games - wins - wins.T, games)
    path = tmp_path / "cross.png"
    assert plot_cross_play(result, str(path), title="test") == str(path)
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 1000


def _matrix(names: list[str]) -> CrossPlayResult:
    k = len(names)
    games = np.where(np.eye(k, dtype=bool), 0.0, 4.0)
    wins = np.triu(np.full((k, k), 3.0), 1) + np.tril(np.ones((k, k)), -1)
    return CrossPlayResult(names, wins, np.zeros((k, k)), games)


def _outside(fig, text) -> bool:
    """Whether any part of a drawn text lies outside the figure (would be cut off on save)."""
    extent = text.get_window_extent(fig.canvas.get_renderer())
    box = fig.bbox
    return (
        extent.x0 < box.x0 - 0.5
        or extent.y0 < box.y0 - 0.5
        or extent.x1 > box.x1 + 0.5
        or extent.y1 > box.y1 + 0.5
    )


@pytest.mark.parametrize(
    "names",
    [["a", "b"], ["random", "zero", "main/v00000010"], [f"main/v{i:08d}" for i in range(8)]],
)
def test_cross_play_figure_keeps_every_label_inside(names, tmp_path):
    from sb3_selfplay.evaluate import cross_play_figure

    fig = cross_play_figure(_matrix(names), title="cross-play: sumo-ants")
    fig.canvas.draw()
    ax, colorbar = fig.axes
    texts = [
        ax.title,
        ax.xaxis.label,
        ax.yaxis.label,
        colorbar.yaxis.label,
        *ax.get_xticklabels(),
        *ax.get_yticklabels(),
    ]
    assert ax.yaxis.label.get_text() and colorbar.yaxis.label.get_text()
    assert [t.get_text() for t in texts if _outside(fig, t)] == []
    # what is saved is that canvas: the PNG has the figure's own size
    path = tmp_path / "cross.png"
    assert plot_cross_play(_matrix(names), str(path)) == str(path)
    import matplotlib.image

    height, width = matplotlib.image.imread(path).shape[:2]
    assert (width, height) == tuple(int(round(v * 100)) for v in fig.get_size_inches())


def test_plot_cross_play_names_the_extra_without_matplotlib(monkeypatch, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'sb3-selfplay\[plot\]'"):
        plot_cross_play(_matrix(["a", "b"]), str(tmp_path / "cross.png"))


def test_progress_bars_are_rich_like_sb3s(monkeypatch):
    import warnings

    from tqdm.rich import tqdm_rich

    import sb3_selfplay.evaluate as evaluate

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no TqdmExperimentalWarning leaks to the user
        bar = evaluate._progress_bar(range(3), desc="games", total=3)
        assert isinstance(bar, tqdm_rich) and list(bar) == [0, 1, 2]
        bar.close()
    bars: list[str] = []

    def recording(iterable, desc, total=None):
        bars.append(desc)
        return iterable

    monkeypatch.setattr(evaluate, "_progress_bar", recording)
    players = {"a": "zero", "b": "zero"}
    cross_play(SumoGame(body="ant", max_steps=2), players, n_games=1, progress=True)
    play_match(SumoGame(body="ant", max_steps=2), "zero", "zero", n_games=1, progress=True)
    assert bars == ["cross-play", "sumo-ants games"]
