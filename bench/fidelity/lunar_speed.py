"""LunarLander throughput: Gymnasium 1.4's LunarLander-v3 (Box2D 2.3) and `cargo xtask bench-env --env lunar-lander`, timed back to back.

Both sides time single-thread `step` calls only (the random policy's sampling and the resets are
timed apart), over the same number of random steps, resetting with the next seed at the end of an
episode. Gymnasium is timed twice per round: through `gymnasium.make` (its wrappers, as users
call it) and on the unwrapped env (Box2D and the env's own Python only, the faster); the ratio is
to the unwrapped one. The rounds alternate (Gymnasium, ours, Gymnasium, ...) so both see the same
machine load. Prints a Markdown table with the ratio of the medians and writes the figures as JSON.

    bench/fidelity/.venv/bin/python bench/fidelity/lunar_speed.py [--steps 100000] [--rounds 3] [--json FILE]

Needs the venv of `bench/fidelity/setup.sh`; run from anywhere (it finds the repository root).
"""

import argparse
import json
import os
import statistics
import subprocess
import time

import gymnasium
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def gymnasium_round(steps, seed, unwrapped):
    made = gymnasium.make("LunarLander-v3")
    env = made.unwrapped if unwrapped else made
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    step_s = reset_s = 0.0
    resets = 0
    for _ in range(steps):
        action = int(rng.integers(4))
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        step_s += time.perf_counter() - t
        if terminated or truncated:
            seed += 1
            t = time.perf_counter()
            env.reset(seed=seed)
            reset_s += time.perf_counter() - t
            resets += 1
    made.close()
    return {"steps_per_second": steps / step_s, "resets": resets, "mean_reset_microseconds": 1e6 * reset_s / max(resets, 1)}


def ours_round(steps, seed):
    cmd = ["cargo", "xtask", "bench-env", "--env", "lunar-lander", "--steps", str(steps), "--seed", str(seed), "--json"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="where to write the figures")
    args = parser.parse_args()
    # Build first, so that no round pays for compiling.
    subprocess.run(["cargo", "build", "-q", "-p", "xtask"], cwd=ROOT, check=True)
    rows = []
    for r in range(args.rounds):
        made = gymnasium_round(args.steps, args.seed, unwrapped=False)
        g = gymnasium_round(args.steps, args.seed, unwrapped=True)
        o = ours_round(args.steps, args.seed)
        rows.append((made, g, o))
        print(f"round {r + 1}: Gymnasium {made['steps_per_second']:,.0f} steps/s made, "
              f"{g['steps_per_second']:,.0f} unwrapped; ours {o['steps_per_second']:,.0f}", flush=True)
    made = statistics.median(m["steps_per_second"] for m, _, _ in rows)
    gym = statistics.median(g["steps_per_second"] for _, g, _ in rows)
    ours = statistics.median(o["steps_per_second"] for _, _, o in rows)
    print()
    print(f"LunarLander-v3, random actions, {args.steps:,} steps per round, {args.rounds} rounds alternating "
          f"(step calls only, single thread):")
    print()
    print("| round | Gymnasium 1.4 (Box2D 2.3), `gymnasium.make` | unwrapped | ours | ours / unwrapped |")
    print("| --- | --- | --- | --- | --- |")
    for i, (m, g, o) in enumerate(rows):
        print(f"| {i + 1} | {m['steps_per_second']:,.0f} | {g['steps_per_second']:,.0f} | {o['steps_per_second']:,.0f} | "
              f"{o['steps_per_second'] / g['steps_per_second']:.1f}x |")
    print(f"| median | {made:,.0f} | {gym:,.0f} | {ours:,.0f} | {ours / gym:.1f}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"steps": args.steps, "rounds": [{"gymnasium_made": m, "gymnasium_unwrapped": g, "ours": o}
                                                       for m, g, o in rows],
                       "median_gymnasium_made": made, "median_gymnasium_unwrapped": gym, "median_ours": ours,
                       "ratio": ours / gym}, f, indent=1)


if __name__ == "__main__":
    main()
