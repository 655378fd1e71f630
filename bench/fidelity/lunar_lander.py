"""LunarLander side by side: Gymnasium 1.4 (Box2D 2.3) against qe-dagger's port (its own Box2D-style solver), from the same random draws.

For every seed and variant (discrete, continuous) this records one Gymnasium episode of its own
heuristic, with every value its `np_random.uniform` returned (terrain, initial push, engine
dispersions; padded to a full 1000 steps from the same generator), and replays it on our port
(`cargo run -p il-envs --example lunar_replay`):

- closed loop: our heuristic on our port from the same draws, against Gymnasium's on Gymnasium
  (return, length, how episodes end: the expert-return distributions, paired seed by seed);
- open loop: Gymnasium's actions replayed on our port, the state compared step by step in each
  phase of Gymnasium's episode (descent before the first leg touches, touchdown for 30 steps
  after, settling afterwards).

It prints the tables as Markdown (the LunarLander part of docs/FIDELITY.md) and writes the
figures as JSON. Run by `bench/fidelity/run.sh`; needs the venv of `bench/fidelity/setup.sh`.
"""

import argparse
import json
import math
import statistics
import subprocess
import sys

import numpy as np
import gymnasium
from gymnasium.envs.box2d.lunar_lander import heuristic
from gymnasium.utils import seeding

MAX_STEPS = 1000
TOUCHDOWN_STEPS = 30
STATE_NAMES = ["x", "y", "vx", "vy", "angle", "angular velocity"]


class RecordingGenerator:
    """A numpy Generator that remembers every value `uniform` returned."""

    def __init__(self, generator):
        self.generator = generator
        self.values = []

    def uniform(self, low=0.0, high=1.0, size=None):
        v = self.generator.uniform(low, high, size)
        self.values.extend(float(x) for x in np.atleast_1d(v))
        return v

    def __getattr__(self, name):
        raise AttributeError(f"the harness records only uniform draws; the env called {name}")


def gymnasium_episode(env, seed, continuous):
    """One episode of Gymnasium's heuristic, with its draws padded to a full-length episode."""
    generator, _ = seeding.np_random(seed)
    recorder = RecordingGenerator(generator)
    env.unwrapped._np_random = recorder
    obs, _ = env.reset()
    observations = [obs.tolist()]
    actions, rewards = [], []
    end = "time"
    for _ in range(MAX_STEPS):
        a = heuristic(env.unwrapped, obs)
        obs, reward, terminated, _, _ = env.step(a)
        actions.append(a.tolist() if continuous else int(a))
        observations.append(obs.tolist())
        rewards.append(float(reward))
        if terminated:
            if reward == 100:
                end = "rest"
            elif abs(obs[0]) >= 1.0:
                end = "out"
            else:
                end = "crash"
            break
    # The dispersions the rest of a 1000-step episode would have drawn (reset step included).
    wanted = 12 + 2 + 2 * (MAX_STEPS + 1)
    while len(recorder.values) < wanted:
        recorder.uniform(-1.0, 1.0)
    return {
        "seed": seed,
        "continuous": continuous,
        "draws": recorder.values,
        "actions": actions,
        "observations": observations,
        "rewards": rewards,
        "end": end,
    }


def both_legs_down(observations):
    """The first step after which both leg flags are set, or None."""
    return next((i for i, o in enumerate(observations) if o[6] and o[7]), None)


def summary(returns, lengths, ends, down):
    """The figures of one side; `down` is each episode's first step with both legs down."""
    n = len(returns)
    settle = [length - d for length, d, e in zip(lengths, down, ends) if e == "rest" and d is not None]
    return {
        "episodes": n,
        "mean_return": statistics.fmean(returns),
        "median_return": statistics.median(returns),
        "share_at_least_200": sum(r >= 200 for r in returns) / n,
        "share_below_0": sum(r < 0 for r in returns) / n,
        "mean_length": statistics.fmean(lengths),
        "ends": {k: sum(e == k for e in ends) for k in ["rest", "crash", "out", "time"]},
        "mean_steps_from_both_legs_down_to_rest": statistics.fmean(settle) if settle else None,
    }


def phases(gym_observations):
    """Step ranges of Gymnasium's episode: descent, touchdown, settling (indices of observations)."""
    n = len(gym_observations)
    first = next((i for i, o in enumerate(gym_observations) if o[6] or o[7]), n)
    touch_end = min(n, first + TOUCHDOWN_STEPS)
    return {"descent": range(0, first), "touchdown": range(first, touch_end), "settling": range(touch_end, n)}


def open_loop_errors(episodes, replays):
    """Per phase: mean absolute difference of each state value, the share of steps whose leg
    flags differ, and how many steps the phase held, over all episodes."""
    out = {}
    for name in ["descent", "touchdown", "settling"]:
        sums = [0.0] * 6
        flags = 0
        steps = 0
        for ep, rep in zip(episodes, replays):
            ours = rep["open_loop"]["observations"]
            for i in phases(ep["observations"])[name]:
                if i >= len(ours):
                    break
                g, o = ep["observations"][i], ours[i]
                for k in range(6):
                    sums[k] += abs(g[k] - o[k])
                flags += (g[6] != o[6]) + (g[7] != o[7])
                steps += 1
        out[name] = {
            "steps": steps,
            "mean_abs_difference": {STATE_NAMES[k]: sums[k] / max(steps, 1) for k in range(6)},
            "leg_flag_mismatch": flags / max(2 * steps, 1),
        }
    return out


def first_divergence(episodes, replays, tolerance):
    """Median first step at which |dx| or |dy| exceeds `tolerance` (observation units)."""
    firsts = []
    for ep, rep in zip(episodes, replays):
        ours = rep["open_loop"]["observations"]
        n = min(len(ours), len(ep["observations"]))
        firsts.append(next((i for i in range(n) if max(abs(ep["observations"][i][0] - ours[i][0]),
                                                     abs(ep["observations"][i][1] - ours[i][1])) > tolerance), n))
    return statistics.median(firsts)


def markdown(results):
    lines = []
    for variant, r in results.items():
        g, o, p = r["gymnasium"], r["ours"], r["paired"]
        lines += [
            f"### LunarLander, {variant}: the heuristic, {g['episodes']} seeds (closed loop)",
            "",
            "| | Gymnasium 1.4 (Box2D 2.3) | ours | difference |",
            "| --- | --- | --- | --- |",
            f"| mean return | {g['mean_return']:.1f} | {o['mean_return']:.1f} | {o['mean_return'] - g['mean_return']:+.1f} |",
            f"| median return | {g['median_return']:.1f} | {o['median_return']:.1f} | {o['median_return'] - g['median_return']:+.1f} |",
            f"| share of returns ≥ 200 | {g['share_at_least_200']:.3f} | {o['share_at_least_200']:.3f} | {o['share_at_least_200'] - g['share_at_least_200']:+.3f} |",
            f"| share of returns < 0 | {g['share_below_0']:.3f} | {o['share_below_0']:.3f} | {o['share_below_0'] - g['share_below_0']:+.3f} |",
            f"| mean length | {g['mean_length']:.1f} | {o['mean_length']:.1f} | {100 * (o['mean_length'] / g['mean_length'] - 1):+.1f} % |",
            f"| mean steps from both legs down to rest | {g['mean_steps_from_both_legs_down_to_rest']:.1f} | "
            f"{o['mean_steps_from_both_legs_down_to_rest']:.1f} | "
            f"{o['mean_steps_from_both_legs_down_to_rest'] - g['mean_steps_from_both_legs_down_to_rest']:+.1f} |",
            "| ends: rest / crash / out / time | "
            + " / ".join(str(g["ends"][k]) for k in ["rest", "crash", "out", "time"])
            + " | "
            + " / ".join(str(o["ends"][k]) for k in ["rest", "crash", "out", "time"])
            + " | |",
            "",
            f"Paired by seed (same terrain, push and dispersions): mean |Δ return| {p['mean_abs_return_difference']:.1f}, "
            f"same ending on {100 * p['same_end']:.1f} % of seeds.",
            "",
            f"Open loop (Gymnasium's actions replayed on ours), mean |difference| per phase of Gymnasium's "
            f"episode; the median episode's x or y first differs by more than 0.01 at step {r['first_divergence_step']:g}:",
            "",
            "| phase | steps | " + " | ".join(STATE_NAMES) + " | leg flags differ |",
            "| --- | --- | " + " | ".join("---" for _ in STATE_NAMES) + " | --- |",
        ]
        for name, e in r["open_loop"].items():
            d = e["mean_abs_difference"]
            lines.append(f"| {name} | {e['steps']} | " + " | ".join(f"{d[k]:.4f}" for k in STATE_NAMES)
                         + f" | {100 * e['leg_flag_mismatch']:.1f} % |")
        lines.append("")
    return "\n".join(lines)


def replay(cmd, payload, expected):
    done = subprocess.run(cmd, input=payload, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the replay {cmd} failed: {done.stderr.strip()}")
    replays = [json.loads(line) for line in done.stdout.splitlines()]
    if len(replays) != expected:
        sys.exit(f"the replay answered {len(replays)} episodes of {expected}")
    return replays


def sweep_markdown(rows):
    lines = [
        "### LunarLander: other solver settings, the same seeds (closed loop, ours minus Gymnasium)",
        "",
        "| settings | variant | mean return | share ≥ 200 | share < 0 | mean length | steps from both legs down to rest |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, variant, g, o in rows:
        lines.append(
            f"| {label} | {variant} | {o['mean_return'] - g['mean_return']:+.1f} "
            f"| {o['share_at_least_200'] - g['share_at_least_200']:+.3f} "
            f"| {o['share_below_0'] - g['share_below_0']:+.3f} "
            f"| {100 * (o['mean_length'] / g['mean_length'] - 1):+.1f} % "
            f"| {o['mean_steps_from_both_legs_down_to_rest'] - g['mean_steps_from_both_legs_down_to_rest']:+.1f} |"
        )
    lines.append("")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--replay", required=True, help="the lunar_replay example's command line, as a JSON list")
    parser.add_argument("--sweep", default="[]",
                        help='other solver settings to compare, as a JSON list of ["label", ["--option", "value", ...]]')
    parser.add_argument("--json", required=True, help="where to write the figures")
    args = parser.parse_args()
    replay_cmd = json.loads(args.replay)
    sweep = json.loads(args.sweep)
    results = {}
    sweep_rows = []
    for continuous in [False, True]:
        variant = "continuous" if continuous else "discrete"
        env = gymnasium.make("LunarLander-v3", continuous=continuous)
        episodes = [gymnasium_episode(env, seed, continuous) for seed in range(args.episodes)]
        env.close()
        payload = "".join(json.dumps({k: e[k] for k in ["continuous", "draws", "actions"]}) + "\n" for e in episodes)
        replays = replay(replay_cmd, payload, len(episodes))
        gym_returns = [sum(e["rewards"]) for e in episodes]
        gym_summary = summary(gym_returns, [len(e["actions"]) for e in episodes], [e["end"] for e in episodes],
                              [both_legs_down(e["observations"]) for e in episodes])
        for label, options in sweep:
            other = [r["closed_loop"] for r in replay(replay_cmd + options, payload, len(episodes))]
            sweep_rows.append((label, variant, gym_summary, summary(
                [c["return"] for c in other], [c["length"] for c in other], [c["end"] for c in other],
                [c["both_legs_down"] for c in other])))
        ours = [r["closed_loop"] for r in replays]
        results[variant] = {
            "gymnasium": gym_summary,
            "ours": summary([c["return"] for c in ours], [c["length"] for c in ours], [c["end"] for c in ours],
                            [c["both_legs_down"] for c in ours]),
            "paired": {
                "mean_abs_return_difference": statistics.fmean(abs(a - c["return"]) for a, c in zip(gym_returns, ours)),
                "same_end": statistics.fmean(e["end"] == c["end"] for e, c in zip(episodes, ours)),
            },
            "open_loop": open_loop_errors(episodes, replays),
            "first_divergence_step": first_divergence(episodes, replays, 0.01),
        }
        print(f"{variant}: done", file=sys.stderr)
    with open(args.json, "w") as f:
        json.dump({"default": results, "sweep": [
            {"settings": label, "variant": v, "gymnasium": g, "ours": o} for label, v, g, o in sweep_rows]}, f, indent=1)
    print(markdown(results))
    if sweep_rows:
        print(sweep_markdown(sweep_rows))


if __name__ == "__main__":
    main()
