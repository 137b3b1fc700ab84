"""How a player's Sumo Ants games against a motionless ant go: what touches what, how high the
other ant's torso is while they touch, how fast the player moves into it.

The player takes seat 0, ``zero`` seat 1, at the game's randomization level (default 1, the
measured game). Per game it prints the outcome, the steps, the first step with contact, how far
the other ant's centre of mass moved from its start, the other ant's
torso height averaged over the steps with contact (a motionless ant's rests at 0.872 m), the
player's speed toward the other ant over the same steps, the steps with contact, the other
ant's distance to the ring's edge at the first contact and at the end (below 0: out), how the
game ended (who fell or left the ring, or the time limit), and the body pairs in contact most
often; then the tally of the endings and the same averaged over the games that the player won
and over the others. Last, what the player was paid: its dense reward per step, term by term,
and its return mixed as in training (``--alpha``, default 0.5: ``alpha * dense + (1 - alpha) *
sparse``) for each way a game ended, with the game's shaping terms set by ``--game-kwargs``
(as in the run that trained the player): does surviving to the time limit pay more than
falling early? Steps before ``--settle`` (default 50: the drop onto the ring takes about
40) are left out of the contact figures, so that a contact while the ants still fall does not
count as a lift. Last, where the player wins: its wins, draws and losses by the ring's radius
and by the other ant's start distance to the edge (bins of 0.5 m), and with ``--plot`` the same
as a PNG of stacked bars.

    python benchmarks/sumo_contact.py                      # the released v1 agent
    python benchmarks/sumo_contact.py --player runs/x/run/final/agent0-0/v00000010.safetensors \
        --game-kwargs '{"gap_cost_weight": 1, "push_reward_weight": 3}' --games 100 \
        --plot outcomes.png
"""

from __future__ import annotations

import argparse
import collections
from dataclasses import dataclass, field

import mujoco
import numpy as np
from _common import default_zoo
from sb3_selfplay.envs import make_game

from sb3_selfplay.cli import json_object
from sb3_selfplay.opponents import make_opponent
from sb3_selfplay.reference import load_reference_agent

RELEASED = "agent-zoo_sumo_ants_agent_parameters-v1.pkl"


@dataclass
class Game:
    """What one game showed."""

    outcome: str
    steps: int
    radius: float
    edge_at_start: float
    first_contact: int | None
    other_moved: float
    other_z_touching: float
    speed_toward: float
    contact_steps: int
    edge_at_contact: float
    edge_at_end: float
    ended: str
    dense: dict[str, float]
    sparse: float
    pairs: list[tuple[tuple[str, str], int]] = field(default_factory=list)


def _body_names(model: mujoco.MjModel) -> list[str]:
    """Each body's name; a foot (unnamed in the released XML) is named after its leg."""
    names = []
    for body in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if name is None:
            parent = model.body_parentid[body]
            name = f"{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, parent)}_foot"
        names.append(name)
    return names


def _edge(game) -> float:
    """How far the other ant's torso is from the ring's edge (m; below 0: out)."""
    return float(game.radius - game.agents[1].torso_radius(game.data))


def _ended(game) -> str:
    """How the game ended: ``"time"``, or who (``player``, ``other``) fell or left the ring."""
    how = []
    for seat, who in enumerate(("player", "other")):
        agent = game.agents[seat]
        if agent.torso_z(game.data) <= game.body.sumo_fallen_z:
            how.append(f"{who} fell")
        elif agent.torso_radius(game.data) > game.radius:
            how.append(f"{who} out")
    return ", ".join(how) or "time"


def play(player, game, seed: int, settle: int = 50) -> Game:
    """One game of ``player`` (seat 0) against ``zero`` (seat 1); contacts count from step
    ``settle`` on."""
    zero = make_opponent("zero", game.observation_spaces[1], game.action_spaces[1])
    names = _body_names(game.model)
    seat_of = np.full(game.model.nbody, -1)
    for seat, agent in enumerate(game.agents):
        seat_of[agent.body_ids] = seat
    observations, _ = game.reset(seed=seed)
    player.reset()
    start = game.agents[1].com(game.data)[:2].copy()
    edge_at_start = _edge(game)
    pairs: collections.Counter = collections.Counter()
    heights, speeds, first, edge_at_contact = [], [], None, float("nan")
    dense: collections.Counter = collections.Counter()
    while True:
        before = game.agents[0].com(game.data)[:2].copy()
        actions = [player.act(observations[0]), zero.act(observations[1])]
        observations, terminated, truncated, infos = game.step(actions)
        dense.update(
            {k: v for k, v in infos[0].items() if k.startswith("reward_") and k != "reward_sparse"}
        )
        data = game.data
        touching = False
        landed = game.steps >= settle
        for contact in data.contact[: data.ncon] if landed else ():
            a, b = (game.model.geom_bodyid[g] for g in (contact.geom1, contact.geom2))
            if {seat_of[a], seat_of[b]} == {0, 1}:
                touching = True
                pairs[tuple(sorted((names[a], names[b])))] += 1
        if touching:
            if first is None:
                first, edge_at_contact = game.steps, _edge(game)
            me, other = (agent.com(data)[:2] for agent in game.agents)
            toward = (other - me) / max(float(np.linalg.norm(other - me)), 1e-9)
            heights.append(game.agents[1].torso_z(data))
            speeds.append(float((me - before) @ toward) / game.dt)
        if terminated or truncated:
            break
    edge_at_end = _edge(game)
    moved = float(np.linalg.norm(game.agents[1].com(game.data)[:2] - start))
    return Game(
        outcome=infos[0].get("outcome", "draw"),
        steps=game.steps,
        radius=float(game.radius),
        edge_at_start=edge_at_start,
        first_contact=first,
        other_moved=moved,
        other_z_touching=float(np.mean(heights)) if heights else float("nan"),
        speed_toward=float(np.mean(speeds)) if speeds else float("nan"),
        contact_steps=len(speeds),
        edge_at_contact=edge_at_contact,
        edge_at_end=edge_at_end,
        ended=_ended(game),
        dense=dict(dense),
        sparse=float(infos[0]["reward_sparse"]),
        pairs=pairs.most_common(3),
    )


def _summary(label: str, games: list[Game]) -> str:
    if not games:
        return f"{label}: none"
    touched = [g for g in games if g.first_contact is not None]
    z = np.mean([g.other_z_touching for g in touched]) if touched else float("nan")
    speed = np.mean([g.speed_toward for g in touched]) if touched else float("nan")
    at_contact = np.mean([g.edge_at_contact for g in touched]) if touched else float("nan")
    steps = np.mean([g.contact_steps for g in touched]) if touched else float("nan")
    return (
        f"{label}: {len(games)} games, contact in {len(touched)}, other ant moved"
        f" {np.mean([g.other_moved for g in games]):.2f} m, its torso while touching {z:.3f} m,"
        f" speed toward it while touching {speed:.2f} m/s, steps touching {steps:.0f},"
        f" its distance to the edge at first contact {at_contact:.2f} m and at the end"
        f" {np.mean([g.edge_at_end for g in games]):.2f} m"
    )


def _pay(games: list[Game], alpha: float) -> list[str]:
    """The dense reward per step, term by term, and the mixed return, per way of ending."""
    lines = []
    terms = sorted({k for g in games for k in g.dense})
    steps = sum(g.steps for g in games)
    per_step = ", ".join(
        f"{k.removeprefix('reward_')} {sum(g.dense.get(k, 0.0) for g in games) / steps:+.2f}"
        for k in terms
    )
    lines.append(f"dense reward per step over all games: {per_step}")
    by_end: dict[str, list[Game]] = collections.defaultdict(list)
    for g in games:
        by_end[f"{g.outcome} ({g.ended})"].append(g)
    for end, group in sorted(by_end.items()):
        mixed = [alpha * g.dense["reward_dense"] + (1 - alpha) * g.sparse for g in group]
        lines.append(
            f"{end}: {len(group)} games, {np.mean([g.steps for g in group]):.0f} steps,"
            f" dense return {np.mean([g.dense['reward_dense'] for g in group]):.0f},"
            f" sparse {np.mean([g.sparse for g in group]):.0f}, mixed (alpha {alpha})"
            f" {np.mean(mixed):.0f}"
        )
    return lines


#: what the outcome tables and the plot split the games by: field of Game, label, bin width (m)
_SPLITS = (
    ("radius", "ring radius", 0.5),
    ("edge_at_start", "other ant to the edge at the start", 0.5),
)
_OUTCOMES = (("win", "tab:green"), ("draw", "tab:gray"), ("loss", "tab:red"))


def _bins(games: list[Game], key: str, width: float) -> list[tuple[float, list[Game]]]:
    """The games by ``key`` in bins of ``width`` (each bin's lower edge, its games)."""
    groups: dict[float, list[Game]] = collections.defaultdict(list)
    for g in games:
        groups[float(np.floor(getattr(g, key) / width) * width)].append(g)
    return sorted(groups.items())


def _outcome_tables(games: list[Game]) -> list[str]:
    """Wins, draws and losses by ring radius and by the other ant's start distance to the
    edge: where (on which rings, from which starts) the player wins."""
    lines = []
    for key, label, width in _SPLITS:
        lines.append(f"by {label}:")
        for low, group in _bins(games, key, width):
            count = collections.Counter(g.outcome for g in group)
            lines.append(
                f"  [{low:.1f}, {low + width:.1f}) m: {len(group):3d} games, won {count['win']}"
                f" ({count['win'] / len(group):.0%}), drew {count['draw']}, lost {count['loss']}"
            )
    return lines


def _plot_outcomes(games: list[Game], title: str, path: str) -> None:
    """Stacked bars of the outcome shares per bin of each split, the games per bin on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(_SPLITS), figsize=(5 * len(_SPLITS), 3.8), sharey=True)
    for ax, (key, label, width) in zip(axes, _SPLITS, strict=True):
        bins = _bins(games, key, width)
        x = np.arange(len(bins))
        bottom = np.zeros(len(bins))
        for outcome, color in _OUTCOMES:
            share = np.array([sum(g.outcome == outcome for g in b) / len(b) for _, b in bins])
            ax.bar(x, share, bottom=bottom, color=color, label=outcome)
            bottom += share
        for i, (_, group) in enumerate(bins):
            ax.text(i, 1.01, f"n={len(group)}", ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, [f"{low:.1f}-{low + width:.1f}" for low, _ in bins])
        ax.set_xlabel(f"{label} (m)")
        ax.set_ylim(0, 1.1)
    axes[0].set_ylabel("share of games against zero")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(_OUTCOMES), fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--player", default=None, help="a snapshot file (default: the released v1 agent)"
    )
    parser.add_argument("--zoo", default=str(default_zoo()), help="folder of the released files")
    parser.add_argument("--games", type=int, default=20)
    parser.add_argument("--randomization", type=float, default=1.0)
    parser.add_argument("--settle", type=int, default=50, help="steps before contacts count")
    parser.add_argument(
        "--game-kwargs", type=json_object, default={}, help="JSON game keyword arguments"
    )
    parser.add_argument("--alpha", type=float, default=0.5, help="weight of the dense reward")
    parser.add_argument(
        "--plot", default=None, help="a PNG of the outcomes by ring radius and start (optional)"
    )
    parser.add_argument("--title", default=None, help="the plot's title")
    args = parser.parse_args()
    game = make_game(
        "sumo-ants", parallel=False, randomization=args.randomization, **args.game_kwargs
    )
    if args.player is None:
        player = load_reference_agent(f"{args.zoo}/{RELEASED}", "sumo-ants", seat=0)
        label = f"released {RELEASED}"
    else:
        player = make_opponent(
            args.player, game.observation_spaces[0], game.action_spaces[0], deterministic=True
        )
        label = args.player
    print(f"{label} (seat 0) vs zero, randomization {args.randomization}, {args.game_kwargs}")
    games = []
    for index in range(args.games):
        result = play(player, game, seed=1000 + index, settle=args.settle)
        games.append(result)
        print(
            f"game {index:2d}: {result.outcome:4s} ({result.ended}) {result.steps:3d} steps,"
            f" first contact"
            f" {result.first_contact}, other ant moved {result.other_moved:.2f} m, its torso"
            f" while touching {result.other_z_touching:.3f} m, speed toward it"
            f" {result.speed_toward:.2f} m/s, {result.contact_steps} steps touching, to the"
            f" edge {result.edge_at_contact:.2f} m at contact, {result.edge_at_end:.2f} m at the"
            f" end, {result.pairs}"
        )
    ends = collections.Counter(g.ended for g in games)
    print("how the games ended: " + ", ".join(f"{k} {n}" for k, n in ends.most_common()))
    print(_summary("won", [g for g in games if g.outcome == "win"]))
    print(_summary("not won", [g for g in games if g.outcome != "win"]))
    for line in _pay(games, args.alpha):
        print(line)
    for line in _outcome_tables(games):
        print(line)
    if args.plot:
        title = args.title or f"{label} vs zero, randomization {args.randomization}"
        _plot_outcomes(games, title, args.plot)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
