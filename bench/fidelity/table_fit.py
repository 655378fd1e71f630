"""Fits the table contact of our Fetch gripper servo to the MuJoCo probes (`fetch_probes.py`).

    python bench/fidelity/table_fit.py mujoco_probes.jsonl

Our grip site follows `x'' = K (target - x) - C x' + sag` (constants of
crates/il-envs/src/fetch/constants.rs). Over the table, below the height z0 where the fingertips
come within MuJoCo's 1 mm contact margin of it, the table pushes back with
`n = max(0, k (z0 - z) - c z')` and brakes the horizontal motion by `mu n` (Coulomb: it stops
the gripper, never reverses it). This script integrates that model at the 2 ms substep, as the
Rust servo does, on the table probes (rest, press, slide, slide pressing, slide pressing
lightly, all from the Push start), and grid-searches k, c and mu for the least squared error of
the grip position over all their steps. Prints the best fit and its per-probe errors.
Standard library only.
"""

import itertools
import json
import math
import sys

K, C, SAG = 2800.0, 119.0, (0.0705, 0.0, -0.6165)
DT, SUBSTEPS, SCALE = 0.002, 20, 0.05
# The fingertips' lowest point is 0.0185 m below the grip site (finger box centre 0.02 above,
# half height 0.0385); MuJoCo's contacts start 1 mm before touching (geom margin 0.001).
Z0 = 0.4 + 0.0185 + 0.001
PROBES = ["rest on the table", "press down on the table", "slide on the table", "slide pressing down",
          "slide pressing down lightly"]
ACTIONS = {"rest on the table": (0, 0, 0), "press down on the table": (0, 0, -1), "slide on the table": (1, 0, 0),
           "slide pressing down": (1, 0, -1), "slide pressing down lightly": (1, 0, -0.3)}


def simulate(start, action, steps, k, c, mu):
    pos, vel = list(start), [0.0, 0.0, 0.0]
    out = []
    for _ in range(steps):
        target = [pos[i] + SCALE * action[i] for i in range(3)]
        for _ in range(SUBSTEPS):
            acc = [K * (target[i] - pos[i]) - C * vel[i] + SAG[i] for i in range(3)]
            n = max(0.0, k * (Z0 - pos[2]) - c * vel[2]) if pos[2] < Z0 else 0.0
            acc[2] += n
            for i in range(3):
                vel[i] += acc[i] * DT
            speed = math.hypot(vel[0], vel[1])
            if speed > 0.0:
                keep = max(0.0, speed - mu * n * DT) / speed
                vel[0] *= keep
                vel[1] *= keep
            for i in range(3):
                pos[i] += vel[i] * DT
        out.append(list(pos))
    return out


def error(probes, k, c, mu):
    per = {}
    for name, steps in probes.items():
        sim = simulate(steps[0]["grip"], ACTIONS[name], len(steps) - 1, k, c, mu)
        per[name] = sum((s[i] - m["grip"][i]) ** 2 for s, m in zip(sim, steps[1:]) for i in (0, 2))
    return sum(per.values()), per


def table_probes(lines):
    """The table probes' steps by name, from `fetch_probes.py`'s JSON lines (parsed)."""
    return {p["name"]: p["steps"] for p in lines if p["name"] in PROBES}


def fit(probes):
    """The least-squares (k, c, mu) on `probes` (`table_probes`' result): a grid, then refined."""
    grid = itertools.product([10000, 15000, 20000, 25000, 30000, 35000, 40000, 50000, 60000],
                             [0, 50, 100, 150, 200, 300, 400], [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    k, c, mu = min(grid, key=lambda g: error(probes, *g)[0])
    for scale in (0.5, 0.2, 0.1):  # refine around the grid point
        around = itertools.product([k * (1 + scale * d) for d in (-1, -0.5, 0, 0.5, 1)],
                                   [max(0.0, c + 200 * scale * d) for d in (-1, -0.5, 0, 0.5, 1)],
                                   [mu * (1 + scale * d) for d in (-1, -0.5, 0, 0.5, 1)])
        k, c, mu = min(around, key=lambda g: error(probes, *g)[0])
    return k, c, mu


def main():
    with open(sys.argv[1]) as f:
        probes = table_probes(json.loads(line) for line in f)
    k, c, mu = fit(probes)
    total, per = error(probes, k, c, mu)
    print(json.dumps({"z0": Z0, "stiffness": round(k), "damping": round(c, 1), "friction": round(mu, 3),
                      "rms_error_m": {n: math.sqrt(e / (2 * (len(probes[n]) - 1))) for n, e in per.items()}}, indent=1))
    for name, steps in probes.items():
        sim = simulate(steps[0]["grip"], ACTIONS[name], len(steps) - 1, k, c, mu)
        print(name)
        for s, m in zip(sim, steps[1:]):
            print(f"  x {s[0]:.4f} (MuJoCo {m['grip'][0]:.4f})  z {s[2]:.4f} (MuJoCo {m['grip'][2]:.4f})")


if __name__ == "__main__":
    main()
