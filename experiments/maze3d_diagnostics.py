"""Supervised checks of the Maze3d pixel pipeline, apart from reinforcement learning.

    python experiments/maze3d_diagnostics.py [--scenario A] [--width 32 --height 24] [--steps 1500]
        [--checks localisation behaviour-cloning]

A Maze3d frame is a function of the agent's cell and heading (13 × 13 × 4 states) and of the sign
channel, so every frame the agent can see is rendered once here and the checks train on that table:

1. **Localisation**: the appendix-B.2 encoder (`PixelEncoder`) with linear readouts learns the cell's x,
   its y (13 classes each) and the heading (4) from one frame; accuracy on a held-out fifth of the
   states (chance: 1/13, 1/13, 1/4).
2. **Behaviour cloning with μ given**: the encoder and μ → the first action of a shortest path to the
   rewarding goal (breadth-first search over (cell, heading); ties broken towards forward, then left).
   The greedy policy is then rolled out from the scenario's start for μ = −1 and +1: how often it
   reaches the right goal within the episode's 100 steps.

3. **Aliasing**: how many of the states' frames are distinct, the best action accuracy any function of
   one frame can reach on the shortest-path plan (the plan's majority action per distinct frame), and
   where that best frame-reactive policy goes from the start: the ceiling of check 2. And whether the
   shortest path from the start can be followed by a policy of the frame alone (no frame on it asks
   for two different actions): then a reactive policy, such as the informed oracle, can be optimal.

Prints one JSON line per check. Every network and optimiser is the project's: flax and optax.
"""

from __future__ import annotations

import argparse
import collections
import json
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import linen as nn

import envs_jax
from envs_jax.maze2d import GOAL_1, GOAL_2, HALF_WIDTH, HEADING_STEPS, MazeState
from importjax.networks.modules import PixelEncoder

SIDE = 2 * HALF_WIDTH + 1
ACTIONS = (0, 1, 2)  # forward, turn left, turn right: the tie-break order


def all_states() -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 2), headings (N,)) of every cell and heading."""
    cells = np.stack(np.meshgrid(np.arange(SIDE), np.arange(SIDE), indexing="ij"), -1).reshape(-1, 2)
    positions = np.repeat(cells - HALF_WIDTH, 4, axis=0)
    headings = np.tile(np.arange(4), len(cells))
    return positions.astype(np.int32), headings.astype(np.int32)


def frames(env, positions: np.ndarray, headings: np.ndarray, mu: float) -> jax.Array:
    """The observation of each state with task μ (the sign channel shows μ on the sign cell)."""

    def observe(position, heading):
        state = MazeState(position=position, heading=heading, task=jnp.array([mu]), time=0)
        return env.get_obs(state)

    return jax.jit(jax.vmap(observe))(positions, headings)


def step(position: tuple[int, int], heading: int, action: int) -> tuple[tuple[int, int], int]:
    """Maze2d's dynamics on one state (numpy)."""
    if action == 0:
        move = np.asarray(HEADING_STEPS[heading])
        position = tuple(int(v) for v in np.clip(np.add(position, move), -HALF_WIDTH, HALF_WIDTH))
        return position, heading
    return position, (heading + (-1 if action == 1 else 1)) % 4


def shortest_path_actions(goal: tuple[int, int]) -> dict[tuple[tuple[int, int], int], int]:
    """The first action of a shortest path to `goal` from every (cell, heading)."""
    states = [((int(x), int(y)), h) for (x, y), h in zip(*all_states(), strict=True)]
    distance = {s: 0 for s in states if s[0] == goal}
    frontier = collections.deque(distance)
    predecessors = collections.defaultdict(list)
    for s in states:
        for a in ACTIONS:
            predecessors[step(*s, a)].append(s)
    while frontier:  # breadth-first from the goal over reversed transitions
        s = frontier.popleft()
        for p in predecessors[s]:
            if p not in distance:
                distance[p] = distance[s] + 1
                frontier.append(p)
    return {
        s: next(a for a in ACTIONS if distance[step(*s, a)] == distance[s] - 1) if s[0] != goal else 0
        for s in states
    }


class Readout(nn.Module):
    """The pixel encoder, optionally with μ appended to its features, then linear logits per target."""

    classes: tuple[int, ...]
    features: int = 64

    @nn.compact
    def __call__(self, image: jax.Array, extra: jax.Array | None = None) -> tuple[jax.Array, ...]:
        x = PixelEncoder(self.features)(image)
        if extra is not None:
            x = nn.tanh(nn.Dense(self.features)(jnp.concatenate([x, extra], -1)))
        return tuple(nn.Dense(n)(x) for n in self.classes)


def fit(model: Readout, images, extra, labels, steps: int, seed: int):
    """Full-batch Adam on the summed cross-entropies; returns the parameters."""
    params = model.init(jax.random.PRNGKey(seed), images[:1], None if extra is None else extra[:1])
    optimiser = optax.adam(1e-3)

    def loss(params):
        logits = model.apply(params, images, extra)
        losses = map(optax.softmax_cross_entropy_with_integer_labels, logits, labels)
        return sum(loss.mean() for loss in losses)

    @jax.jit
    def update(carry, _):
        params, opt_state = carry
        grads = jax.grad(loss)(params)
        updates, opt_state = optimiser.update(grads, opt_state)
        return (optax.apply_updates(params, updates), opt_state), None

    (params, _), _ = jax.lax.scan(update, (params, optimiser.init(params)), None, length=steps)
    return params


def localisation(env, steps: int, seed: int) -> dict:
    positions, headings = all_states()
    images = frames(env, positions, headings, mu=1.0)
    labels = (positions[:, 0] + HALF_WIDTH, positions[:, 1] + HALF_WIDTH, headings)
    held_out = np.random.default_rng(seed).random(len(headings)) < 0.2
    model = Readout((SIDE, SIDE, 4))
    params = fit(model, images[~held_out], None, [y[~held_out] for y in labels], steps, seed)
    logits = model.apply(params, images[held_out])
    accuracy = [float((z.argmax(-1) == y[held_out]).mean()) for z, y in zip(logits, labels, strict=True)]
    return {
        "check": "localisation",
        "held_out_states": int(held_out.sum()),
        "accuracy_x": round(accuracy[0], 3),
        "accuracy_y": round(accuracy[1], 3),
        "accuracy_heading": round(accuracy[2], 3),
        "chance": [round(1 / SIDE, 3), round(1 / SIDE, 3), 0.25],
    }


def behaviour_cloning(env, steps: int, seed: int) -> dict:
    positions, headings = all_states()
    keys = [((int(x), int(y)), int(h)) for (x, y), h in zip(positions, headings, strict=True)]
    images, extras, actions = [], [], []
    for mu, goal in ((-1.0, GOAL_1), (1.0, GOAL_2)):
        plan = shortest_path_actions(goal)
        images.append(frames(env, positions, headings, mu))
        extras.append(np.full((len(keys), 1), mu, np.float32))
        actions.append(np.array([plan[k] for k in keys]))
    images, extras, actions = jnp.concatenate(images), np.concatenate(extras), np.concatenate(actions)
    model = Readout((3,))
    params = fit(model, images, extras, [actions], steps, seed)
    accuracy = float((model.apply(params, images, extras)[0].argmax(-1) == actions).mean())
    index = {k: i for i, k in enumerate(keys)}
    greedy = np.asarray(model.apply(params, images, extras)[0].argmax(-1)).reshape(2, -1)
    reached = greedy_rollouts(env, lambda row, state: int(greedy[row, index[state]]))
    return {"check": "behaviour cloning", "action_accuracy": round(accuracy, 3), "greedy_rollouts": reached}


def greedy_rollouts(env, act) -> dict[str, str]:
    """Where `act(row, state)` (row 0: μ = −1, 1: μ = +1) goes from the start in 100 steps, per μ."""
    reached = {}
    for row, (mu, goal, other) in enumerate(((-1.0, GOAL_1, GOAL_2), (1.0, GOAL_2, GOAL_1))):
        state, outcome = ((int(env.start[0]), int(env.start[1])), 0), "time out"
        for _ in range(100):
            state = step(*state, act(row, state))
            if state[0] in (goal, other):
                outcome = "right goal" if state[0] == goal else "wrong goal"
                break
        reached[f"mu={mu:+.0f}"] = outcome
    return reached


def shortest_path_from_start(env, plan: dict, goal: tuple[int, int]) -> list[tuple[tuple[int, int], int]]:
    """The states at which the plan acts on its way from the scenario's start to `goal`."""
    state, path = ((int(env.start[0]), int(env.start[1])), 0), []
    while state[0] != goal:
        path.append(state)
        state = step(*state, plan[state])
    return path


def aliasing(env, steps: int, seed: int) -> dict:
    """Distinct frames, and the best one-frame policy's fit to the plan and its rollouts (no training)."""
    positions, headings = all_states()
    keys = [((int(x), int(y)), int(h)) for (x, y), h in zip(positions, headings, strict=True)]
    index = {k: i for i, k in enumerate(keys)}
    result, best_actions, fits = {"check": "aliasing"}, [], []
    for mu, goal in ((-1.0, GOAL_1), (1.0, GOAL_2)):
        plan = shortest_path_actions(goal)
        images = np.asarray(frames(env, positions, headings, mu))
        _, frame_ids = np.unique(images.reshape(len(keys), -1), axis=0, return_inverse=True)
        frame_ids = frame_ids.ravel()
        actions = np.array([plan[k] for k in keys])
        votes = np.zeros((frame_ids.max() + 1, 3), int)
        np.add.at(votes, (frame_ids, actions), 1)
        best = votes.argmax(1)[frame_ids]  # the plan's majority action among the states sharing a frame
        best_actions.append(best)
        fits.append(best == actions)
        result[f"distinct_frames_mu={mu:+.0f}"] = int(frame_ids.max() + 1)
        path = shortest_path_from_start(env, plan, goal)
        taken = {(int(frame_ids[index[state]]), plan[state]) for state in path}
        frames_on_path = {frame for frame, _ in taken}
        result[f"shortest_path_mu={mu:+.0f}"] = {
            "steps": len(path),
            "one_frame_policy_can_follow_it": len(frames_on_path) == len(taken),
        }
    result["states"] = len(keys)
    result["best_one_frame_accuracy"] = round(float(np.concatenate(fits).mean()), 3)
    best_one_frame = lambda row, state: int(best_actions[row][index[state]])  # noqa: E731
    result["best_one_frame_rollouts"] = greedy_rollouts(env, best_one_frame)
    return result


CHECKS = {"localisation": localisation, "behaviour-cloning": behaviour_cloning, "aliasing": aliasing}


def main() -> None:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("--scenario", default="A", choices=("A", "B"))
    parser.add_argument("--width", type=int, default=32)
    parser.add_argument("--height", type=int, default=24)
    parser.add_argument("--steps", type=int, default=1500, help="Adam steps per check")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checks", nargs="+", choices=list(CHECKS), default=list(CHECKS))
    args = parser.parse_args()
    env, _ = envs_jax.make("maze3d", scenario=args.scenario, width=args.width, height=args.height)
    for check in (CHECKS[name] for name in args.checks):
        started = time.perf_counter()
        result = check(env, args.steps, args.seed)
        result.update(scenario=args.scenario, frame=f"{args.width}x{args.height}", steps=args.steps)
        print(json.dumps({**result, "seconds": round(time.perf_counter() - started, 1)}), flush=True)


if __name__ == "__main__":
    main()
