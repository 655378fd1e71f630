"""Fetch side by side: probes and scripted experts on Gymnasium-Robotics' Fetch*-v4 (MuJoCo 3) and on qe-dagger's rapier3d ports.

Probes (`fetch_probes.json`): fixed action sequences from the same start (seed 0's goal, the
block placed by both sides at the same spot) on both envs, `fetch_probes.py` on MuJoCo and
`cargo run -p il-envs --example fetch_probes` on ours; the grip, block and finger trajectories
are compared step by step, per phase (approach: free motion; contact: fingertips on the table
or the block; transport: the block pushed or carried).

Experts: two experts, each on both envs, `--episodes` seeds each (from seed 0; the two envs draw their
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
import math
import os
import subprocess
import sys

import table_fit  # beside this file

HERE = os.path.dirname(os.path.abspath(__file__))

TASKS = [("fetch-reach", "FetchReach-v4", "reach"), ("fetch-push", "FetchPush-v4", "push"),
         ("fetch-pick-and-place", "FetchPickAndPlace-v4", "pick-and-place")]


def lines(command):
    """The JSON lines `command` prints; exits with its stderr if it fails."""
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(command)} failed: {done.stderr.strip()}")
    return [json.loads(line) for line in done.stdout.splitlines()]


def success(args):
    return lines(["cargo", "xtask", "expert-eval", "--json", *args])[0]["success_rate"]


def probes(python):
    spec = os.path.join(HERE, "fetch_probes.json")
    with open(spec) as f:
        spec_of = {p["name"]: p for p in json.load(f)}
    theirs = lines([python, os.path.join(HERE, "fetch_probes.py"), spec])
    ours = lines(["cargo", "run", "-q", "-p", "il-envs", "--example", "fetch_probes", "--", spec])
    print("### Fetch probes: the same actions from the same start on both envs\n")
    print("Distances between MuJoCo's and our trajectories over the probe's steps (the start "
          "excluded); finger velocities are as observed (joint velocity times dt), largest over "
          "the probe and both fingers. The probes are listed in `bench/fidelity/fetch_probes.json`.\n")
    print("| phase | probe | steps | grip: mean / largest distance (mm) | grip z at the end, MuJoCo / ours (m) "
          "| block: mean / largest distance (mm) | finger velocity, MuJoCo / ours |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for a, b in zip(theirs, ours):
        steps = list(zip(a["steps"], b["steps"]))[1:]
        grip = [math.dist(s["grip"], t["grip"]) * 1000 for s, t in steps]
        # Without a placement each side draws its own block: nothing to compare.
        placed = spec_of[a["name"]]["block"] is not None
        block = [math.dist(s["block"], t["block"]) * 1000 for s, t in steps] if placed else None
        finger_theirs = max(abs(v) for s, _ in steps for v in s["finger_qd"])
        finger_ours = max(abs(v) for _, t in steps for v in t["finger_qd"])
        block_cell = f"{sum(block) / len(block):.1f} / {max(block):.1f}" if block else "–"
        print(f"| {spec_of[a['name']]['phase']} | {a['name']} | {len(steps)} | {sum(grip) / len(grip):.1f} / {max(grip):.1f} | "
              f"{steps[-1][0]['grip'][2]:.4f} / {steps[-1][1]['grip'][2]:.4f} | {block_cell} | "
              f"{finger_theirs:.4f} / {finger_ours:.4f} |")
    print()
    k, c, mu = table_fit.fit(table_fit.table_probes(theirs))
    print(f"`bench/fidelity/table_fit.py` on these MuJoCo probes fits the table contact of our gripper servo "
          f"(constants `SURFACE_*` of `crates/il-envs/src/fetch/constants.rs`): stiffness {round(k)} 1/s², "
          f"damping {round(c, 1)} 1/s, friction {round(mu, 3)}.\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--python", required=True, help="the python of the venv with gymnasium-robotics")
    args = parser.parse_args()
    probes(args.python)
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
