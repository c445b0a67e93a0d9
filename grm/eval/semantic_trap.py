"""The semantic trap, measured: RL on a chain with an imperfect progress potential, under each reward.

States 0..L on a line, the goal at L ends the episode; actions left, stay,
right. The potential rises to a "looks almost done" peak at the trap state,
dips right after it (the imperfection a learned progress model has, e.g. while
the gripper occludes the object) and reaches 1 at the goal. The rewards are the
ones `GRMReward` hands out (grm/shaping.py):

- sparse: r_gold only (the true objective);
- naive: Phi(s') - Phi(s) (appendix proof 2: the agent parks at the peak);
- naive + gold: r_gold + Phi(s') - Phi(s);
- shaped (eq. 14): r_gold + gamma Phi(s') - Phi(s), whose optimal policy is sparse's.

Each is solved exactly (value iteration: does its optimal policy agree with
sparse's?) and learned by tabular Q-learning over several seeds (where does the
greedy policy end up, and how fast does it get there?).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from grm.cli_options import option
from grm.shaping import DEFAULT_DELTA, gold_reward, grm_reward, naive_reward

ACTIONS = (-1, 0, 1)  # left, stay, right
REWARDS = ("sparse", "naive", "naive+gold", "shaped")


@dataclass(frozen=True)
class TrapConfig:
    length: int = 12  # the goal state
    trap: int = 4  # where the potential peaks
    trap_progress: float = 0.9  # Phi at the peak (below 1 - delta: no gold there)
    dip_progress: float = 0.1  # Phi just past the peak
    gamma: float = option(0.9, help="Discount of the RL problem (and of the shaping term).")
    delta: float = DEFAULT_DELTA
    episodes: int = option(400, min=1, help="Q-learning episodes per run.")
    horizon: int = 50  # steps before an episode is cut off (not a terminal state)
    seeds: int = option(16, min=1, help="Independent Q-learning runs per reward.")
    epsilon: float = 0.2  # exploration
    learning_rate: float = 0.5
    eval_every: int = 10

    def __post_init__(self):
        if not 0 < self.trap < self.length - 1:
            raise ValueError(f"trap must lie strictly inside the chain (1..{self.length - 2}), got {self.trap}")
        if self.trap_progress >= 1 - self.delta:
            raise ValueError(f"trap_progress {self.trap_progress} would earn the gold reward (>= 1 - delta)")


def potential(config: TrapConfig) -> np.ndarray:
    """Phi over the chain: up to the peak at the trap, a dip, then up to 1 at the goal."""
    c = config
    rise = np.linspace(0, c.trap_progress, c.trap + 1)
    after = np.linspace(c.dip_progress, 1.0, c.length - c.trap)
    return np.concatenate([rise, after])


def transition_rewards(config: TrapConfig, kind: str) -> np.ndarray:
    """(states, actions) reward of each move, the same functions GRMReward uses."""
    phi = potential(config)
    states = np.arange(config.length + 1)
    nxt = next_states(config)
    before, after = phi[states][:, None], phi[nxt]
    if kind == "sparse":
        return gold_reward(after, config.delta)
    if kind == "naive":
        return naive_reward(before, after)
    if kind == "naive+gold":
        return gold_reward(after, config.delta) + naive_reward(before, after)
    if kind == "shaped":
        return grm_reward(before, after, config.gamma, config.delta)
    raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {kind!r}")


def next_states(config: TrapConfig) -> np.ndarray:
    states = np.arange(config.length + 1)
    return np.clip(states[:, None] + np.array(ACTIONS)[None, :], 0, config.length)


def optimal_q(config: TrapConfig, kind: str, iterations: int = 5000) -> np.ndarray:
    """Q* by value iteration; the goal is terminal (no value after it)."""
    rewards, nxt = transition_rewards(config, kind), next_states(config)
    q = np.zeros_like(rewards, dtype=float)
    for _ in range(iterations):
        value = q.max(axis=1)
        value[config.length] = 0.0
        updated = rewards + config.gamma * value[nxt] * (nxt != config.length)
        if np.abs(updated - q).max() < 1e-12:
            break
        q = updated
    return q


def greedy_rollout(config: TrapConfig, q: np.ndarray) -> tuple[bool, int, int]:
    """(reached the goal, steps taken, final state) of the greedy policy from state 0."""
    state, nxt = 0, next_states(config)
    for step in range(1, config.horizon + 1):
        state = int(nxt[state, int(np.argmax(q[state]))])
        if state == config.length:
            return True, step, state
    return False, config.horizon, state


def q_learning(config: TrapConfig, kind: str, seed: int) -> dict[str, Any]:
    """Tabular epsilon-greedy Q-learning on every seed at once; the greedy policy's success along the way."""
    rng = np.random.default_rng(seed)
    rewards, nxt, goal = transition_rewards(config, kind), next_states(config), config.length
    n = config.seeds
    q = np.zeros((n, *rewards.shape))
    rows = np.arange(n)
    curve = []
    for episode in range(config.episodes):
        state, active = np.zeros(n, dtype=int), np.ones(n, dtype=bool)
        for _ in range(config.horizon):
            noisy = q[rows, state] + rng.uniform(0, 1e-9, (n, len(ACTIONS)))  # random tie-breaking
            action = np.where(rng.uniform(size=n) < config.epsilon, rng.integers(0, len(ACTIONS), n),
                              noisy.argmax(axis=1))  # fmt: skip
            after = nxt[state, action]
            target = rewards[state, action] + config.gamma * q[rows, after].max(axis=1) * (after != goal)
            q[rows, state, action] += np.where(active, config.learning_rate * (target - q[rows, state, action]), 0)
            active &= after != goal
            state = np.where(active, after, state)
            if not active.any():
                break
        if (episode + 1) % config.eval_every == 0:
            outcomes = [greedy_rollout(config, q[i]) for i in range(n)]
            curve.append({"episode": episode + 1, "success": float(np.mean([o[0] for o in outcomes]))})
    final = [greedy_rollout(config, q[i]) for i in range(n)]
    stalled = [state for reached, _, state in final if not reached]
    return {
        "success": float(np.mean([r for r, _, _ in final])),
        "steps_to_goal": float(np.mean([s for r, s, _ in final if r])) if any(r for r, _, _ in final) else None,
        "stalled_at": {str(s): stalled.count(s) for s in sorted(set(stalled))},
        "curve": curve,
    }


def run_semantic_trap(config: TrapConfig = TrapConfig(), seed: int = 0) -> dict[str, Any]:
    reference = optimal_q(config, "sparse").argmax(axis=1)[: config.length]
    out: dict[str, Any] = {"config": asdict(config), "potential": potential(config).tolist(), "rewards": {}}
    for kind in REWARDS:
        q = optimal_q(config, kind)
        reached, steps, final = greedy_rollout(config, q)
        out["rewards"][kind] = {
            "optimal": {"reaches_goal": reached, "steps": steps, "final_state": final,
                        "agrees_with_sparse": float((q.argmax(axis=1)[: config.length] == reference).mean())},
            "learned": q_learning(config, kind, seed),
        }  # fmt: skip
    return out
