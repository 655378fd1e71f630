"""Fetch probes on Gymnasium-Robotics' Fetch*-v4 (MuJoCo): fixed action sequences from fixed starts.

    python bench/fidelity/fetch_probes.py bench/fidelity/fetch_probes.json > mujoco.jsonl

Each probe in the JSON file names a task, a block placement (xy offset from the initial grip
position, the block resting on the table; null keeps the task's own draw, or no block) and a
list of `[action, repeats]`. The env is reset with seed 0, the block moved to its placement, and
the actions applied; one JSON line per probe gives, after the reset and after every step, the
grip position, the finger joint positions and velocities (as observed: velocities times dt) and
the block position. `cargo run -p il-envs --example fetch_probes` does the same on our ports;
`fetch.py` compares the two.
"""

import json
import sys

import gymnasium as gym
import gymnasium_robotics
import mujoco
import numpy as np
from gymnasium_robotics.utils import mujoco_utils

IDS = {"fetch-reach": "FetchReach-v4", "fetch-push": "FetchPush-v4", "fetch-pick-and-place": "FetchPickAndPlace-v4"}


def record(obs, has_block):
    o = obs["observation"]
    if has_block:
        return {"grip": o[0:3].tolist(), "finger_q": o[9:11].tolist(), "finger_qd": o[23:25].tolist(),
                "block": o[3:6].tolist()}
    return {"grip": o[0:3].tolist(), "finger_q": o[3:5].tolist(), "finger_qd": o[8:10].tolist(), "block": None}


def run(probe):
    gym.register_envs(gymnasium_robotics)
    env = gym.make(IDS[probe["task"]]).unwrapped
    obs, _ = env.reset(seed=0)
    has_block = env.has_object
    if probe["block"] is not None:
        x = env.initial_gripper_xpos[0] + probe["block"][0]
        y = env.initial_gripper_xpos[1] + probe["block"][1]
        mujoco_utils.set_joint_qpos(env.model, env.data, "object0:joint", [x, y, env.height_offset, 1, 0, 0, 0])
        mujoco_utils.set_joint_qvel(env.model, env.data, "object0:joint", np.zeros(6))
        mujoco.mj_forward(env.model, env.data)
        obs = env._get_obs()
    steps = [record(obs, has_block)]
    for action, repeats in probe["actions"]:
        for _ in range(repeats):
            obs, _, _, _, _ = env.step(np.array(action, dtype=np.float64))
            steps.append(record(obs, has_block))
    env.close()
    return {"name": probe["name"], "steps": steps}


def main():
    with open(sys.argv[1]) as f:
        probes = json.load(f)
    for probe in probes:
        print(json.dumps(run(probe)))


if __name__ == "__main__":
    main()
