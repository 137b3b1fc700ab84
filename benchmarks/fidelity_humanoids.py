"""How long the released humanoid agents stay standing in our games, and what changes it.

Plays each released humanoid agent (Bansal et al., 2018) in its game against a zero-action
opponent (Sumo Humans and Kick and Defend also zoo against zoo), records the torso height of
both seats at every step, and saves one figure per game into ``--figures`` (default
``docs/figures``). Each case is played under one or more *variants* of the physics, applied to
the compiled model of an unmodified game (nothing in the package is patched):

``spec``
    the game as built (SPEC §2: capsule masses as MuJoCo 1.31 computed them).
``modern``
    capsule masses and inertias as modern MuJoCo computes them (``capsule_mass_fix=False``).
``cylinder``
    capsule masses *and* inertias of a cylinder of length ``L + r``, which is how MuJoCo before
    2.1.2 (so the 1.31 the agents were trained on) approximated a capsule.
``ball``
    Kick and Defend only: the ball's contact as the released scene file defines it (default
    geom ``condim=3``, friction ``1 0.005 0.0001``, joint damping ``0.001``) instead of ours.
``hip``
    the released humanoid's ``left_hip_y`` range, -120..20 degrees (gymnasium's asset has
    -110..20).

Heights are measured above the surface the agent stands on (the Sumo ring's top at z = 0.5).
A humanoid *stands* while its torso is at or above 1.0 (judged from step 40 on, after the
agents have settled from their start height or dropped onto the Sumo ring) and has *fallen*
once it drops below 0.8 (0.5 above the ring in Sumo: the game's own fall rule). By default a
game keeps being simulated after its end, up to the time limit, so that the standing time is
not cut short by the game's end (``--no-play-through`` stops at the end); the outcome is the
one of the first end.

``--obs-check`` instead compares, block by block, our observations with each released agent's
own observation filter (its running mean and std), and reads from that filter the body masses
the agent was trained with. ``--ball-roll`` rolls the ball alone under ``spec`` and ``ball``.
``--sumo-ants`` instead plays the four Sumo-Ant agents in both seats against zero-action and
random ants under each variant and prints the win/draw/loss totals (the SPEC's rule: keep the
capsule mass fix for the ant only if the released ants play at least as well with it).

Examples::

    python benchmarks/fidelity_humanoids.py --episodes 5 --variants spec modern --jobs 2
    python benchmarks/fidelity_humanoids.py --games kick-and-defend --variants spec ball
    python benchmarks/fidelity_humanoids.py --sumo-ants --episodes 20 --variants spec modern
    python benchmarks/fidelity_humanoids.py --obs-check --episodes 3 --variants spec modern
    python benchmarks/fidelity_humanoids.py --ball-roll
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import mujoco
import numpy as np
from _common import (
    DEFAULT_FALLEN_Z,
    FALLEN_Z,
    HUMANOID_GAMES,
    REPO,
    SURFACE_Z,
    add_zoo_argument,
    cached,
    episode_seed,
    run_tasks,
)
from sb3_selfplay.envs import make_game
from sb3_selfplay.envs.bodies import BodyModel

from sb3_selfplay.reference import load_reference_agent

VARIANTS = ("spec", "modern", "cylinder", "ball", "hip")
STANDING_Z = 1.0
COLOURS = {
    "spec": "tab:blue",
    "modern": "tab:red",
    "cylinder": "tab:green",
    "ball": "tab:purple",
    "hip": "tab:orange",
}

_Z = "agent-zoo_"
CASES: dict[str, list[tuple[str, str | None, str | None]]] = {
    # game -> [(label, seat-0 file or None for zero action, seat-1 file or None)]
    "run-to-goal-humans": [
        ("agent1 (seat 0) vs zero", _Z + "run-to-goal_humans_agent1_parameters-v1.pkl", None),
        ("zero vs agent2 (seat 1)", None, _Z + "run-to-goal_humans_agent2_parameters-v1.pkl"),
    ],
    "you-shall-not-pass": [
        ("blocker (seat 0) vs zero", _Z + "you-shall-not-pass_agent1_parameters-v1pkl", None),
        ("zero vs runner (seat 1)", None, _Z + "you-shall-not-pass_agent2_parameters-v1.pkl"),
    ],
    "sumo-humans": [
        *[
            (f"v{k} (seat 0) vs zero", _Z + f"sumo_humans_agent_parameters-v{k}.pkl", None)
            for k in (1, 2, 3)
        ],
        *[
            (
                f"v{a} vs v{b}",
                _Z + f"sumo_humans_agent_parameters-v{a}.pkl",
                _Z + f"sumo_humans_agent_parameters-v{b}.pkl",
            )
            for a, b in ((1, 2), (2, 3), (3, 1))
        ],
    ],
    "kick-and-defend": [
        *[
            (
                f"kicker v{k} vs zero",
                _Z + f"kick-and-defend_kicker_agent1_parameters-v{k}.pkl",
                None,
            )
            for k in (1, 2, 3)
        ],
        *[
            (
                f"zero vs keeper v{k}",
                None,
                _Z + f"kick-and-defend_defender_agent2_parameters-v{k}.pkl",
            )
            for k in (1, 2, 3)
        ],
        *[
            (
                f"kicker v{k} vs keeper v{k}",
                _Z + f"kick-and-defend_kicker_agent1_parameters-v{k}.pkl",
                _Z + f"kick-and-defend_defender_agent2_parameters-v{k}.pkl",
            )
            for k in (1, 2, 3)
        ],
    ],
}


# ------------------------------------------------------------------------------ variants
def _capsule_to_cylinder(spec: mujoco.MjSpec) -> None:
    """Replace every capsule by the cylinder MuJoCo < 2.1.2 used for its mass and inertia:
    the capsule's cylindrical part extended by half the radius at both ends."""
    for geom in spec.geoms:
        if geom.type != mujoco.mjtGeom.mjGEOM_CAPSULE:
            continue
        radius = float(geom.size[0])
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        if np.isnan(geom.fromto[0]):
            geom.size[1] = float(geom.size[1]) + radius / 2
        else:
            start, end = np.array(geom.fromto[:3]), np.array(geom.fromto[3:])
            axis = (end - start) / np.linalg.norm(end - start)
            geom.fromto = np.concatenate([start - axis * radius / 2, end + axis * radius / 2])


def body_inertials(body: BodyModel, variant: str) -> dict[str, np.ndarray]:
    """Mass, inertia and inertial frame of every body of one agent, compiled on its own.

    :param body: the body kind.
    :param variant: ``"spec"``, ``"modern"`` or ``"cylinder"``.
    :return: arrays in tree order (the order of :attr:`AgentIndex.body_ids`).
    """
    spec = body.load_spec(capsule_mass_fix=variant == "spec")
    if variant == "cylinder":
        _capsule_to_cylinder(spec)
    model = spec.compile()
    ids = np.flatnonzero(model.body_rootid == model.body("torso").id)
    return {
        name: getattr(model, name)[ids].copy()
        for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat")
    }


def apply_variant(game, variant: str) -> None:
    """Change a built game's compiled model to a variant (see the module docstring)."""
    if variant in ("modern", "cylinder", "spec"):
        for agent in game.agents:
            values = body_inertials(agent.body, variant)
            if len(values["body_mass"]) != len(agent.body_ids):
                raise RuntimeError("body tree of the asset does not match the scene's")
            if variant == "spec":  # self-check: compiling alone reproduces the scene
                if not np.allclose(values["body_mass"], game.model.body_mass[agent.body_ids]):
                    raise RuntimeError("standalone body masses differ from the scene's")
                continue
            for name, value in values.items():
                getattr(game.model, name)[agent.body_ids] = value
        if variant != "spec":
            # Recompute the constants that depend on the masses. mj_setConst also rebuilds the
            # bounding volumes from the current geom sizes, which would shrink the Sumo ring's
            # to the radius drawn at construction; keep the compiled (largest-ring) ones.
            bvh = game.model.bvh_aabb.copy()
            mujoco.mj_setConst(game.model, game.data)
            game.model.bvh_aabb[:] = bvh
    elif variant == "hip":
        for joint in range(game.model.njnt):
            if game.model.joint(joint).name.endswith("/left_hip_y"):
                game.model.jnt_range[joint, 0] = np.deg2rad(-120.0)
    elif variant == "ball":
        if game.scene.ball_geom is None:
            raise ValueError(f"variant 'ball' needs a game with a ball, not {game.name}")
        geom = game.scene.ball_geom
        game.model.geom_condim[geom] = 3
        game.model.geom_friction[geom] = [1.0, 0.005, 0.0001]
        game.model.dof_damping[game.scene.ball_qvel] = 0.001
    else:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")


# -------------------------------------------------------------------------------- playing
def _game(name: str, variant: str):
    def build():
        game = make_game(name, parallel=False)
        apply_variant(game, variant)
        return game

    return cached(("game", name, variant), build)


def _player(zoo: str, file: str | None, game: str, seat: int):
    if file is None:
        return None
    return cached(("agent", file, seat), lambda: load_reference_agent(Path(zoo) / file, game, seat))


@dataclass(frozen=True)
class Task:
    game: str
    case: int
    variant: str
    episode: int
    seed: int
    zoo: str
    play_through: bool
    opponent: str = "zero"  # zero or random, for seats without a file


def play(task: Task) -> tuple[Task, dict]:
    """One episode: heights of both seats at every step, outcome of seat 0 and 1, end step."""
    game = _game(task.game, task.variant)
    if task.game == "sumo-ants":
        files = _ant_case(task.case)
    else:
        _, *files = CASES[task.game][task.case]
    players = [_player(task.zoo, f, task.game, seat) for seat, f in enumerate(files)]
    for player in players:
        if player is not None:
            player.reset()
    rng = np.random.default_rng([task.seed, task.episode, 1])
    observations, _ = game.reset(seed=episode_seed(task.seed, task.episode))
    surface = SURFACE_Z.get(task.game, 0.0)
    heights: list[list[float]] = [[], []]
    result: dict = {}
    while True:
        actions = []
        for seat, player in enumerate(players):
            space = game.action_spaces[seat]
            if player is not None:
                actions.append(player.act(observations[seat]))
            elif task.opponent == "random":
                actions.append(rng.uniform(space.low, space.high))
            else:
                actions.append(np.zeros(space.shape))
        observations, terminated, truncated, infos = game.step(actions)
        for seat in (0, 1):
            heights[seat].append(game.agents[seat].torso_z(game.data) - surface)
        if (terminated or truncated) and not result:
            result = {
                "outcome": [infos[0].get("outcome"), infos[1].get("outcome")],
                "reason": infos[0].get("end_reason", ""),
                "end": game.steps,
                "contact": getattr(game, "contact_happened", None),
                "unstable": bool(infos[0].get("unstable", False)),
            }
        if result and (not task.play_through or game.steps >= game.max_steps or result["unstable"]):
            break
    result["heights"] = [np.round(h, 4).tolist() for h in heights]
    return task, result


def first_below(heights: list[float], level: float, start: int = 0) -> int | None:
    """Steps (1-based) until the height first drops below ``level`` at or after ``start``."""
    for i in range(start, len(heights)):
        if heights[i] < level:
            return i + 1
    return None


#: the standing measures skip the first steps: the agents settle from their start height (and
#: drop from z = 2.5 onto the Sumo ring) before they stand; falls are counted from step 1
SETTLE_STEPS = 40


# ------------------------------------------------------------------------------- summary
def summarize(game: str, case: int, variant: str, results: list[dict]) -> dict:
    label, *files = CASES[game][case]
    seats = [seat for seat, f in enumerate(files) if f is not None]
    fallen_z = FALLEN_Z.get(game, DEFAULT_FALLEN_Z)
    row: dict = {"game": game, "case": label, "variant": variant, "episodes": len(results)}
    side = seats[0]
    outcomes = Counter(r["outcome"][side] for r in results)
    row.update(
        win=outcomes.get("win", 0),
        draw=outcomes.get("draw", 0),
        loss=outcomes.get("loss", 0),
        reported_seat=side,
        median_end=float(np.median([r["end"] for r in results])),
        end_reasons=dict(Counter(r["reason"] for r in results).most_common()),
    )
    for seat in seats:
        stand, fall, frac = [], [], []
        for r in results:
            h = r["heights"][seat]
            start = SETTLE_STEPS
            s = first_below(h, STANDING_Z, start)
            f = first_below(h, fallen_z)
            stand.append(s if s is not None else len(h))
            fall.append(f if f is not None else len(h))
            if len(h) > start:  # games that ended before the settle have no standing share
                frac.append(float(np.mean(np.asarray(h[start:]) >= STANDING_Z)))
        row[f"seat{seat}"] = {
            "median_steps_standing": float(np.median(stand)),
            "median_steps_to_fall": float(np.median(fall)),
            "fell": sum(first_below(r["heights"][seat], fallen_z) is not None for r in results),
            "mean_fraction_standing": float(np.mean(frac)) if frac else float("nan"),
            "steps_recorded": float(np.median([len(r["heights"][seat]) for r in results])),
        }
    return row


def format_rows(rows: list[dict]) -> str:
    header = (
        "| game | case | variant | W/D/L (seat) | median end | agent seat | fell | "
        "median steps to first dip < 1.0 | median steps to fall | time standing |"
    )
    lines = [header, "|" + "---|" * (header.count("|") - 1)]
    for r in rows:
        for key in ("seat0", "seat1"):
            if key not in r:
                continue
            s = r[key]
            share = s["mean_fraction_standing"]
            share_text = "n/a" if np.isnan(share) else f"{100 * share:.0f}%"
            lines.append(
                f"| {r['game']} | {r['case']} | {r['variant']} | {r['win']}/{r['draw']}/"
                f"{r['loss']} (s{r['reported_seat']}) | {r['median_end']:.0f} | {key[-1]} | "
                f"{s['fell']}/{r['episodes']} | {s['median_steps_standing']:.0f} | "
                f"{s['median_steps_to_fall']:.0f} | {share_text} |"
            )
    return "\n".join(lines)


def plot_game(game: str, variants: list[str], results: dict, figures: Path) -> Path:
    """One figure per game: a panel per case, a line per episode and variant (agent seats)."""
    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    cases = CASES[game]
    cols = min(3, len(cases))
    rows = int(np.ceil(len(cases) / cols))
    fig, axes = plt.subplots(
        rows, cols, figsize=(5.2 * cols, 3.4 * rows), squeeze=False, sharey=True
    )
    fallen_z = FALLEN_Z.get(game, DEFAULT_FALLEN_Z)
    for idx, (label, *files) in enumerate(cases):
        ax = axes[idx // cols][idx % cols]
        seats = [seat for seat, f in enumerate(files) if f is not None]
        for variant in variants:
            for r in results.get((idx, variant), []):
                for seat in seats:
                    h = r["heights"][seat]
                    style = "-" if seat == seats[0] else ":"
                    ax.plot(
                        np.arange(1, len(h) + 1),
                        h,
                        style,
                        color=COLOURS[variant],
                        lw=0.9,
                        alpha=0.75,
                    )
                    ax.plot([r["end"]], [h[r["end"] - 1]], "o", color=COLOURS[variant], ms=3)
        ax.axhline(STANDING_Z, color="k", lw=0.7, ls="--")
        ax.axhline(fallen_z, color="grey", lw=0.7, ls="--")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("step")
        ax.set_xlim(0, 500)
        if idx % cols == 0:
            ax.set_ylabel("torso height above surface")
    for idx in range(len(cases), rows * cols):
        axes[idx // cols][idx % cols].axis("off")
    handles = [plt.Line2D([], [], color=COLOURS[v], label=v) for v in variants]
    handles += [
        plt.Line2D([], [], color="k", ls="--", lw=0.7, label=f"standing {STANDING_Z}"),
        plt.Line2D([], [], color="grey", ls="--", lw=0.7, label=f"fallen {fallen_z}"),
        plt.Line2D([], [], color="k", marker="o", ls="", ms=3, label="game ended"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(
        f"{game}: torso height of the released agents (solid: first zoo seat, dotted: second)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
    figures.mkdir(parents=True, exist_ok=True)
    path = figures / f"fidelity_{game}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------ sumo ants
def _ant_case(case: int) -> tuple[str | None, str | None]:
    version, seat = divmod(case, 2)
    file = _Z + f"sumo_ants_agent_parameters-v{version + 1}.pkl"
    return (file, None) if seat == 0 else (None, file)


def run_sumo_ants(args: argparse.Namespace) -> int:
    variants = [v for v in args.variants if v != "ball"]
    tasks = [
        Task("sumo-ants", case, v, ep, args.seed, str(args.zoo), False, opp)
        for v in variants
        for opp in ("zero", "random")
        for case in range(8)
        for ep in range(args.episodes)
    ]
    totals: dict[tuple[str, str], Counter] = {}
    for task, r in _run(tasks, args):
        seat = task.case % 2
        totals.setdefault((task.variant, task.opponent), Counter())[r["outcome"][seat]] += 1
        totals.setdefault((task.variant, "all"), Counter())[r["outcome"][seat]] += 1
    print(f"# Sumo Ants: v1..v4 in both seats, {args.episodes} episodes per pairing\n")
    print("| variant | opponent | games | win | draw | loss |\n|---|---|---|---|---|---|")
    for (variant, opp), c in sorted(totals.items()):
        n = sum(c.values())
        print(
            f"| {variant} | {opp} | {n} | {c['win']} ({100 * c['win'] / n:.0f}%) | "
            f"{c['draw']} ({100 * c['draw'] / n:.0f}%) | {c['loss']} "
            f"({100 * c['loss'] / n:.0f}%) |"
        )
    return 0


# ---------------------------------------------------------------------- observation check
def observation_blocks(game: str) -> list[tuple[str, int]]:
    """Names and lengths of the observation blocks of a humanoid game (SPEC §2 order)."""
    own = [
        ("qpos", 22 if game == "kick-and-defend" else 24),
        ("qvel", 23),
        ("cinert", 130),
        ("cvel", 78),
        ("qfrc_actuator", 23),
        ("cfrc_ext", 78),
    ]
    if game == "kick-and-defend":
        return own + [("opponent", 24), ("ball", 3), ("goal", 3)]
    extra = [("opponent xy", 2), ("torso xmat", 9), ("ring", 4)] if game == "sumo-humans" else []
    return own + [("opponent qpos", 24)] + extra


def filter_stats(player) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of a released agent's observation filter (as its policy applies them)."""
    count = float(player._w["ob_rms/count"])
    mean = player._w["ob_rms/sum"].astype(np.float64) / count
    var = player._w["ob_rms/sumsq"].astype(np.float64) / count - mean**2
    return mean, np.sqrt(np.maximum(var, 1e-2))


def observation_check(args: argparse.Namespace) -> int:
    """Per block, how far our observations lie from the released agent's own filter (mean
    |z-score| over the first ``--obs-steps`` steps of ``--episodes`` games against a zero
    opponent), and the body masses the filter says the agent was trained with (the last of the
    10 ``cinert`` numbers of a body is its mass, constant during training)."""
    variants = [v for v in args.variants if v in ("spec", "modern", "cylinder")]
    print(
        f"# Observation check: mean |z| per block, {args.episodes} episodes x "
        f"{args.obs_steps} steps against a zero opponent\n"
    )
    mass_rows = []
    for game in args.games:
        cases = [c for c in CASES[game] if (c[1] is None) != (c[2] is None)]
        names = [n for n, _ in observation_blocks(game)]
        print(f"### {game}\n\n| agent | variant | " + " | ".join(names) + " |")
        print("|" + "---|" * (len(names) + 2))
        for label, *files in cases:
            seat = 0 if files[0] is not None else 1
            player = _player(str(args.zoo), files[seat], game, seat)
            mean, std = filter_stats(player)
            for variant in variants:
                g = _game(game, variant)
                scores = []
                for ep in range(args.episodes):
                    player.reset()
                    obs, _ = g.reset(seed=episode_seed(args.seed, ep))
                    for _ in range(args.obs_steps):
                        scores.append(np.abs((obs[seat] - mean) / std))
                        actions = [np.zeros(sp.shape) for sp in g.action_spaces]
                        actions[seat] = player.act(obs[seat])
                        obs, terminated, _, _ = g.step(actions)
                        if terminated:
                            break
                z = np.asarray(scores)
                cells, start = [], 0
                for _, size in observation_blocks(game):
                    cells.append(f"{z[:, start : start + size].mean():.2f}")
                    start += size
                print(f"| {label} | {variant} | " + " | ".join(cells) + " |")
                if variant == variants[0]:
                    offset = 22 + 23 if game == "kick-and-defend" else 24 + 23
                    trained = mean[offset : offset + 130].reshape(13, 10)[:, 9]
                    masses = {
                        v: _game(game, v).model.body_mass[g.agents[seat].body_ids] for v in variants
                    }
                    mass_rows.append((game, label, trained, masses))
        print()
    print("### Body masses: trained (read from the filter) and ours\n")
    if mass_rows:
        game, label, trained, _ = mass_rows[0]
        print(
            f"Trained per-body masses of {game} {label} (kg, tree order, torso first): "
            f"{np.round(trained, 3).tolist()}\n"
        )
    print(
        "| game | agent | trained total (kg) | "
        + " | ".join(f"{v} total (max per-body diff)" for v in variants)
        + " |"
    )
    print("|" + "---|" * (3 + len(variants)))
    for game, label, trained, masses in mass_rows:
        cells = [f"{m.sum():.3f} ({np.abs(m - trained).max():.3f})" for m in masses.values()]
        print(f"| {game} | {label} | {trained.sum():.3f} | " + " | ".join(cells) + " |")
    return 0


# ------------------------------------------------------------------------------ ball roll
def ball_roll(args: argparse.Namespace) -> int:
    """Roll the Kick-and-Defend ball alone along the floor at 3 m/s and report how far it goes
    (the agents are moved 10 m away), under ``spec`` and ``ball``."""
    print(
        "| variant | ball condim | ball friction | x at 0.5 s | x at 1 s | x at 2 s | "
        "speed at 2 s |\n|---|---|---|---|---|---|---|"
    )
    for variant in ("spec", "ball"):
        game = make_game("kick-and-defend", parallel=False)
        apply_variant(game, variant)
        model, data = game.model, game.data
        game.reset(seed=args.seed)
        for seat, agent in enumerate(game.agents):
            start = agent.qpos_slice.start
            data.qpos[start : start + 3] = (-10.0, 10.0 if seat else -10.0, 1.4)
        data.qpos[game.scene.ball_qpos] = (0.0, 0.0, 0.15, 1.0, 0.0, 0.0, 0.0)
        data.qvel[game.scene.ball_qvel] = (3.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(model, data)
        marks = {round(t / model.opt.timestep): t for t in (0.5, 1.0, 2.0)}
        xs = {}
        for i in range(1, max(marks) + 1):
            mujoco.mj_step(model, data)
            if i in marks:
                xs[marks[i]] = float(data.qpos[game.scene.ball_qpos][0])
        speed = float(np.linalg.norm(data.qvel[game.scene.ball_qvel][:3]))
        geom = game.scene.ball_geom
        print(
            f"| {variant} | {model.geom_condim[geom]} | "
            f"{np.round(model.geom_friction[geom], 4).tolist()} | {xs[0.5]:.2f} | "
            f"{xs[1.0]:.2f} | {xs[2.0]:.2f} | {speed:.2f} |"
        )
    return 0


# ----------------------------------------------------------------------------------- main
def _run(tasks: list[Task], args: argparse.Namespace):
    return run_tasks(play, tasks, args.jobs, progress=not args.no_progress)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--games", nargs="+", default=list(HUMANOID_GAMES), choices=list(HUMANOID_GAMES)
    )
    parser.add_argument("--variants", nargs="+", default=["spec", "modern"], choices=VARIANTS)
    parser.add_argument("--episodes", type=int, default=5, help="episodes per case and variant")
    add_zoo_argument(parser)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--figures", type=Path, default=REPO / "docs" / "figures")
    parser.add_argument(
        "--no-play-through",
        dest="play_through",
        action="store_false",
        help="stop recording when the game ends",
    )
    parser.add_argument(
        "--sumo-ants",
        action="store_true",
        help="compare Sumo Ants under the variants instead (no figures)",
    )
    parser.add_argument(
        "--obs-check",
        action="store_true",
        help="compare our observations with each agent's observation filter instead (no figures)",
    )
    parser.add_argument(
        "--ball-roll",
        action="store_true",
        help="roll the Kick-and-Defend ball alone under spec and ball instead",
    )
    parser.add_argument(
        "--obs-steps", type=int, default=150, help="steps per episode of --obs-check"
    )
    parser.add_argument(
        "--no-figures", dest="figures_on", action="store_false", help="do not write figures"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="write summaries (and traces) as JSON"
    )
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.jobs < 1:
        parser.error("--episodes and --jobs must be >= 1")
    if not args.zoo.is_dir():
        parser.error(
            f"zoo folder {args.zoo} not found (pass --zoo DIR or set SB3_SELFPLAY_BANSAL_ZOO)"
        )
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.sumo_ants:
        return run_sumo_ants(args)
    if args.obs_check:
        return observation_check(args)
    if args.ball_roll:
        return ball_roll(args)
    tasks = []
    for game in args.games:
        variants = [v for v in args.variants if v != "ball" or game == "kick-and-defend"]
        for case in range(len(CASES[game])):
            for variant in variants:
                for ep in range(args.episodes):
                    tasks.append(
                        Task(game, case, variant, ep, args.seed, str(args.zoo), args.play_through)
                    )
    start = time.perf_counter()
    results: dict[str, dict[tuple[int, str], list[dict]]] = {g: {} for g in args.games}
    for task, r in _run(tasks, args):
        results[task.game].setdefault((task.case, task.variant), []).append((task.episode, r))
    for game in results:
        for key, items in results[game].items():
            results[game][key] = [r for _, r in sorted(items, key=lambda t: t[0])]
    order = {v: i for i, v in enumerate(args.variants)}
    rows = [
        summarize(game, case, variant, rs)
        for game in args.games
        for (case, variant), rs in sorted(
            results[game].items(), key=lambda kv: (kv[0][0], order[kv[0][1]])
        )
    ]
    print(
        f"# Released humanoids: {args.episodes} episodes per case and variant, seed "
        f"{args.seed}, play-through {args.play_through}, "
        f"{time.perf_counter() - start:.0f} s on {args.jobs} process(es)\n"
    )
    print(format_rows(rows))
    print()
    for game in args.games if args.figures_on else ():
        variants = [v for v in args.variants if v != "ball" or game == "kick-and-defend"]
        print(f"figure: {plot_game(game, variants, results[game], args.figures)}")
    if args.out is not None:
        traces = {
            f"{g}|{CASES[g][c][0]}|{v}": rs for g in results for (c, v), rs in results[g].items()
        }
        args.out.write_text(json.dumps({"summaries": rows, "traces": traces}))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
