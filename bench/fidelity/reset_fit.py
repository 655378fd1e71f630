"""Fits the state Box2D leaves LunarLander in after its reset step, as an affine function of the initial push.

Gymnasium's reset creates the lander, pushes it with a random force (fx, fy) and takes one no-op
step, during which Box2D's solver pulls the legs (created 0.63 m from their joints) into place.
That state is exactly affine in (fx, fy): this script fits it over seeds 0..299 and prints the
coefficients and the largest residual. `crates/il-envs/src/lunar_lander/physics.rs`
(`ResetState::after_push`) uses these numbers, so the port starts every episode where Box2D does.

Run with the venv of `bench/fidelity/setup.sh`: `bench/fidelity/.venv/bin/python bench/fidelity/reset_fit.py`.
"""

import numpy as np
import gymnasium
from gymnasium.utils import seeding

W, H = 600 / 30, 400 / 30
NAMES = [
    "origin x - W/2",
    "origin y - H",
    "angle",
    "angular velocity",
    "velocity x",
    "velocity y",
    "leg 0 angle from the lander",
    "leg 1 angle from the lander",
    "leg 0 angular velocity from the lander",
    "leg 1 angular velocity from the lander",
]


def main():
    env = gymnasium.make("LunarLander-v3")
    u = env.unwrapped
    pushes, states = [], []
    for seed in range(300):
        env.reset(seed=seed)
        generator, _ = seeding.np_random(seed)
        generator.uniform(0, H / 2, size=(12,))
        fx, fy = generator.uniform(-1000, 1000), generator.uniform(-1000, 1000)
        lander, legs = u.lander, u.legs
        pushes.append([fx, fy, 1.0])
        states.append(
            [lander.position[0] - W / 2, lander.position[1] - H, lander.angle, lander.angularVelocity,
             lander.linearVelocity[0], lander.linearVelocity[1]]
            + [leg.angle - lander.angle for leg in legs]
            + [leg.angularVelocity - lander.angularVelocity for leg in legs]
        )
    x, y = np.array(pushes), np.array(states)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    residual = np.abs(x @ coef - y).max(axis=0)
    print(f"{'value':<40} {'per fx':>14} {'per fy':>14} {'constant':>14} {'max residual':>13}")
    for k, name in enumerate(NAMES):
        print(f"{name:<40} {coef[0, k]:>14.6e} {coef[1, k]:>14.6e} {coef[2, k]:>14.6e} {residual[k]:>13.1e}")


if __name__ == "__main__":
    main()
