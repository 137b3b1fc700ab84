"""Evaluation: matches between two players, cross-play matrices and ratings fitted from them.

A *player* is anything :func:`~sb3_selfplay.opponents.make_opponent` accepts: ``"random"``,
``"zero"``, a snapshot file, a loaded reference agent, an SB3 model.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .envs import TwoPlayerGame, make_game
from .opponents import make_opponent
from .snapshot_format import SnapshotInfo

__all__ = [
    "CrossPlayResult",
    "MatchResult",
    "cross_play",
    "cross_play_figure",
    "fit_elo",
    "play_match",
    "plot_cross_play",
    "wilson_interval",
]


def wilson_interval(successes: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% by default)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class MatchResult:
    """Outcomes of ``n`` games from player A's side."""

    wins: int = 0
    draws: int = 0
    losses: int = 0
    episode_lengths: list[int] = field(default_factory=list)
    #: how the games ended, the game's ``info["end_reason"]`` -> games (e.g. ``"time limit"``)
    end_reasons: Counter[str] = field(default_factory=Counter)

    @property
    def n(self) -> int:
        return self.wins + self.draws + self.losses

    @property
    def win_rate(self) -> float:
        return self.wins / self.n if self.n else float("nan")

    @property
    def win_interval(self) -> tuple[float, float]:
        """95% Wilson interval of the win rate."""
        return wilson_interval(self.wins, self.n)

    def __add__(self, other: MatchResult) -> MatchResult:
        """The games of both results together (e.g. a match played in parts, a seat each)."""
        return MatchResult(
            self.wins + other.wins,
            self.draws + other.draws,
            self.losses + other.losses,
            [*self.episode_lengths, *other.episode_lengths],
            self.end_reasons + other.end_reasons,
        )

    def __str__(self) -> str:
        low, high = self.win_interval
        return (
            f"{self.n} games: {self.wins} won, {self.draws} drawn, {self.losses} lost; "
            f"win rate {self.win_rate:.1%} (95% CI {low:.1%}-{high:.1%})"
        )


def _make_game(game: str | TwoPlayerGame, game_kwargs: Mapping[str, Any] | None) -> TwoPlayerGame:
    if isinstance(game, TwoPlayerGame):
        return game
    return make_game(game, parallel=False, **dict(game_kwargs or {}))


def _progress_bar(iterable: Iterable[Any], desc: str, total: int | None = None) -> Iterable[Any]:
    """``iterable`` behind a rich progress bar, the kind SB3's ``progress_bar=True`` draws
    (``tqdm.rich``), so training and evaluation look the same."""
    from tqdm import TqdmExperimentalWarning
    from tqdm.rich import tqdm

    with warnings.catch_warnings():  # tqdm.rich warns that it is "experimental", as in SB3
        warnings.filterwarnings("ignore", category=TqdmExperimentalWarning)
        return tqdm(iterable, desc=desc, total=total)


def _check_trained_for(player: Any, game: TwoPlayerGame) -> None:
    """Refuse a snapshot player whose header names another game (or another reading of it:
    :attr:`~sb3_selfplay.envs.game.TwoPlayerGame.observation_tag`)."""
    info = getattr(getattr(player, "snapshot", None), "info", None)
    if isinstance(info, SnapshotInfo):
        info.check_game(
            game.observation_tag, "this game is", hint=" (build it with the run's game kwargs)"
        )


def _for_seat(player: Any, seat: int, what: str) -> Any:
    """The player of ``seat``: itself, or its entry when it is a mapping seat -> player."""
    if not isinstance(player, Mapping):
        return player
    if seat not in player:
        raise ValueError(f"{what} has players for seats {sorted(player)}, none for seat {seat}")
    return player[seat]


def play_match(
    game: str | TwoPlayerGame,
    player_a: Any,
    player_b: Any,
    n_games: int = 100,
    seat_a: int | str = "alternate",
    seed: int = 0,
    deterministic: bool = True,
    game_kwargs: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> MatchResult:
    """Play ``n_games`` between two players and count outcomes from A's side.

    :param game: game name or a built game.
    :param player_a: first player: anything :func:`~sb3_selfplay.opponents.make_opponent`
        takes, or a mapping seat -> such a player for a pair of seat-specific policies (the
        released Run to Goal agents, a run trained with ``seats="separate"``).
    :param player_b: second player (the same kinds).
    :param n_games: number of games.
    :param seat_a: A's seat: 0, 1, or ``"alternate"`` (symmetric games only; asymmetric games
        need an explicit seat, e.g. 0 for the kicker).
    :param seed: seed of the first game (game ``i`` uses ``seed + i``).
    :param deterministic: snapshot and model players play their mean action.
    :param game_kwargs: keyword arguments of the game when built by name.
    :param progress: show a progress bar.
    """
    env = _make_game(game, game_kwargs)
    if seat_a == "alternate" and not env.symmetric:
        raise ValueError(
            f"{env.name} is asymmetric: pass seat_a=0 ({env.roles[0]}) or seat_a=1 ({env.roles[1]})"
        )
    if seat_a not in ("alternate", 0, 1):
        raise ValueError(f"seat_a must be 0, 1 or 'alternate', got {seat_a!r}")
    if int(n_games) < 1:
        raise ValueError(f"n_games must be >= 1, got {n_games}")
    seats_of_a = [seat_a] * n_games if seat_a != "alternate" else [i % 2 for i in range(n_games)]
    players: dict[int, tuple[Any, Any]] = {}
    for s in set(seats_of_a):
        a = make_opponent(
            _for_seat(player_a, s, "player_a"),
            env.observation_spaces[s],
            env.action_spaces[s],
            deterministic=deterministic,
            seed=seed,
        )
        b = make_opponent(
            _for_seat(player_b, 1 - s, "player_b"),
            env.observation_spaces[1 - s],
            env.action_spaces[1 - s],
            deterministic=deterministic,
            seed=seed + 1,
        )
        for player in (a, b):
            _check_trained_for(player, env)
        players[s] = (a, b)
    result = MatchResult()
    games: Iterable[int] = range(n_games)
    if progress:
        games = _progress_bar(games, desc=f"{env.name} games", total=n_games)
    for i in games:
        s = seats_of_a[i]
        a, b = players[s]
        seated = (a, b) if s == 0 else (b, a)
        observations, _ = env.reset(seed=seed + i)
        for p in seated:
            p.reset()
        while True:
            actions = [p.act(o) for p, o in zip(seated, observations, strict=True)]
            observations, terminated, truncated, infos = env.step(actions)
            if terminated or truncated:
                break
        outcome = infos[s].get("outcome", "draw")
        result.wins += outcome == "win"
        result.draws += outcome == "draw"
        result.losses += outcome == "loss"
        result.episode_lengths.append(env.steps)
        if "end_reason" in infos[s]:
            result.end_reasons[infos[s]["end_reason"]] += 1
    return result


@dataclass
class CrossPlayResult:
    """Cross-play among players: ``wins[i, j]`` = games row ``i`` won against column ``j``."""

    names: list[str]
    wins: np.ndarray
    draws: np.ndarray
    games: np.ndarray

    @property
    def win_rates(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.games > 0, self.wins / self.games, np.nan)

    def ratings(self) -> dict[str, float]:
        """Elo ratings fitted from this matrix (see :func:`fit_elo`)."""
        return fit_elo(self.names, self.wins, self.draws, self.games)


def cross_play(
    game: str | TwoPlayerGame,
    players: Mapping[str, Any],
    n_games: int = 20,
    seed: int = 0,
    deterministic: bool = True,
    game_kwargs: Mapping[str, Any] | None = None,
    progress: bool = True,
) -> CrossPlayResult:
    """Every pair of players plays ``n_games`` (seats alternate in symmetric games; in
    asymmetric games each row plays seat 0 against every column on seat 1).

    :param game: game name or a built game.
    :param players: name -> player.
    :param n_games: games per pair.
    :param seed: first seed.
    :param deterministic: snapshot and model players play their mean action.
    :param game_kwargs: keyword arguments of the game.
    :param progress: show a progress bar over pairs.
    """
    names = list(players)
    k = len(names)
    if k < 2:
        raise ValueError("cross_play needs at least two players")
    env = _make_game(game, game_kwargs)
    symmetric = env.symmetric
    wins, draws, games = (np.zeros((k, k)) for _ in range(3))
    pairs = [(i, j) for i in range(k) for j in range(k) if (i < j if symmetric else i != j)]
    iterator: Iterable[tuple[int, int]] = pairs
    if progress:
        iterator = _progress_bar(pairs, desc="cross-play", total=len(pairs))
    for i, j in iterator:
        result = play_match(
            env,
            players[names[i]],
            players[names[j]],
            n_games=n_games,
            seat_a="alternate" if symmetric else 0,
            seed=seed,
            deterministic=deterministic,
        )
        wins[i, j] += result.wins
        draws[i, j] += result.draws
        games[i, j] += result.n
        if symmetric:
            wins[j, i] += result.losses
            draws[j, i] += result.draws
            games[j, i] += result.n
    return CrossPlayResult(names, wins, draws, games)


def fit_elo(
    names: list[str],
    wins: np.ndarray,
    draws: np.ndarray,
    games: np.ndarray,
    iterations: int = 2000,
    learning_rate: float = 10.0,
    prior_games: float = 1.0,
) -> dict[str, float]:
    """Elo ratings maximising the Bradley-Terry likelihood of the matrix (draws count half).

    Cell ``(i, j)`` holds ``games[i, j]`` games of row ``i`` against column ``j``, scored from
    ``i``'s side; a player's rating is fitted to its row *and* its column. Every cell counts
    with weight 1/2, so that a mirrored matrix (symmetric cross-play, where each game fills
    both ``(i, j)`` and ``(j, i)``) counts each game once. A weak prior (``prior_games`` draws
    against an average player) keeps ratings finite for players that won or lost everything.
    Ratings are centred on a mean of 1000.

    :param names: player names, in matrix order.
    :param wins: ``wins[i, j]``: games row ``i`` won against column ``j``.
    :param draws: ``draws[i, j]``: games drawn between them.
    :param games: ``games[i, j]``: games played between them.
    :param iterations: gradient-ascent iterations.
    :param learning_rate: step size (Elo points per unit of excess score per game).
    :param prior_games: strength of the prior, in drawn games against a 1000-rated player.
    :return: name -> Elo rating.
    """
    k = len(names)
    score = wins + 0.5 * draws
    ratings = np.zeros(k)
    scale = math.log(10) / 400
    games_per_player = 0.5 * (games.sum(axis=1) + games.sum(axis=0))
    for _ in range(iterations):
        diff = ratings[:, None] - ratings[None, :]
        expected = 1.0 / (1.0 + np.exp(-scale * diff))
        surprise = score - games * expected  # row's excess score in each cell
        gradient = 0.5 * (surprise.sum(axis=1) - surprise.sum(axis=0))
        gradient += prior_games * (0.5 - 1.0 / (1.0 + np.exp(-scale * ratings)))
        ratings += learning_rate * gradient / max(games_per_player.max(), 1.0)
        ratings -= ratings.mean()
    return {name: float(1000 + r) for name, r in zip(names, ratings, strict=True)}


def _import_pyplot() -> Any:
    """matplotlib's pyplot on the non-interactive Agg backend, or an error naming the extra."""
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError(
            "plotting needs matplotlib, which sb3-selfplay lists as an extra: "
            "pip install 'sb3-selfplay[plot]'"
        ) from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def cross_play_figure(result: CrossPlayResult, title: str = "cross-play") -> Any:
    """The win-rate matrix as a heatmap (a matplotlib ``Figure``; needs the ``plot`` extra).

    The layout is constrained, so every label (long player names included) lies inside the
    figure.

    :param result: the cross-play matrix.
    :param title: the figure title.
    """
    plt = _import_pyplot()
    names = result.names
    k = len(names)
    rates = result.win_rates
    fig, ax = plt.subplots(
        figsize=(max(4.5, 1.8 + 0.8 * k), max(3.6, 1.4 + 0.7 * k)), layout="constrained"
    )
    image = ax.imshow(rates, vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(k), names, rotation=45, ha="right")
    ax.set_yticks(range(k), names)
    for (i, j), value in np.ndenumerate(rates):
        if not np.isnan(value):
            ax.text(j, i, f"{value:.2f}", ha="center", va="center", color="w", fontsize=8)
    ax.set_xlabel("opponent (column)")
    ax.set_ylabel("player (row)")
    ax.set_title(title)
    fig.colorbar(image, ax=ax, label="win rate of row vs column")
    return fig


def plot_cross_play(result: CrossPlayResult, path: str, title: str = "cross-play") -> str:
    """Save the win-rate matrix as a PNG heatmap (see :func:`cross_play_figure`) and return its
    path. Needs matplotlib (the ``plot`` extra)."""
    fig = cross_play_figure(result, title=title)
    try:
        fig.savefig(path, dpi=100)
    finally:
        _import_pyplot().close(fig)
    return path
