"""Fetch side by side: scripted experts on Gymnasium-Robotics' Fetch*-v4 (MuJoCo 3) and on qe-dagger's rapier3d ports.

Two experts, each on both envs, `--episodes` seeds each (from seed 0; the two envs draw their
goals and blocks with their own generators, so these are distributions, not paired episodes):
- il-envs' `FetchExpert`, written against our ports (`--expert-of` on the MuJoCo side);
- `bench/fidelity/fetch_expert.py`, written against the MuJoCo tasks.
An env that behaves like the original gives each expert the same success on both. The MuJoCo
tasks are served by `python/gym_env.py` (`--keys observation,desired_goal`, the layout our ports
observe); everything goes through `cargo xtask expert-eval --json`. Prints the Markdown table of
docs/FIDELITY.md's Fetch section. Run by `bench/fidelity/run.sh`.
"""

import argparse
import json
import subprocess
import sys

TASKS = [("fetch-reach", "FetchReach-v4", "reach"), ("fetch-push", "FetchPush-v4", "push"),
         ("fetch-pick-and-place", "FetchPickAndPlace-v4", "pick-and-place")]


def success(args):
    done = subprocess.run(["cargo", "xtask", "expert-eval", "--json", *args], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"expert-eval {' '.join(args)} failed: {done.stderr.strip()}")
    return json.loads(done.stdout)["success_rate"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--python", required=True, help="the python of the venv with gymnasium-robotics")
    args = parser.parse_args()
    n = ["--episodes", str(args.episodes)]
    rows = []
    for ours, theirs, name in TASKS:
        mujoco = ["--env-cmd", f"{args.python} python/gym_env.py gymnasium_robotics:{theirs} --keys observation,desired_goal"]
        bench_expert = ["--expert-cmd", f"{args.python} bench/fidelity/fetch_expert.py {name}"]
        rows.append((
            ours,
            success(["--env", ours, *n]),
            success([*mujoco, "--expert-of", ours, *n]),
            success([*mujoco, *bench_expert, *n]),
            success(["--env", ours, *bench_expert, *n]),
        ))
        print(f"{ours}: done", file=sys.stderr)
    print(f"### Fetch: scripted experts' success at the end of 50-step episodes, {args.episodes} seeds per cell\n")
    print("| task | `FetchExpert` (ours) on ours | on MuJoCo | difference | `fetch_expert.py` (MuJoCo's) on MuJoCo | on ours | difference |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for task, a, b, c, d in rows:
        print(f"| `{task}` | {100 * a:.1f} % | {100 * b:.1f} % | {100 * (b - a):+.1f} | "
              f"{100 * c:.1f} % | {100 * d:.1f} % | {100 * (d - c):+.1f} |")
    print()


if __name__ == "__main__":
    main()
