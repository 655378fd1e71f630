"""Scripted Fetch experts written against Gymnasium-Robotics' Fetch*-v4 (MuJoCo), over qe-dagger's expert protocol.

    python3 bench/fidelity/fetch_expert.py reach|push|pick-and-place

reads one query per line, `{"obs": [...], "expert_obs": [...]}`, where the values are the
original's `observation` followed by `desired_goal` (as `python/gym_env.py --keys
observation,desired_goal` serves them, and as our Fetch ports observe), and answers
`{"action": [dx, dy, dz, gripper]}`. The rules use only the original's observation layout
(grip position 0:3, object position 3:6, finger positions 9:11, goal last) and are written from
the MuJoCo tasks' behaviour, independently of il-envs' own `FetchExpert`, so that running this
expert on both the originals and our ports (`bench/fidelity/run.sh`) compares the envs, not one
expert tuned to one of them. Every rule is a function of the current observation alone, so any
stored state can be labelled. Standard library only.
"""

import json
import math
import sys

GAIN = 10.0  # an action of 1 moves the grip 5 cm; 10 x the error closes it in a few steps
BLOCK_HALF = 0.025
PUSH_SPEED = 0.5  # of the full action while pushing: faster pushes turn the block off line


def clip(v):
    return max(-1.0, min(1.0, v))


def towards(grip, target, gripper, speed=1.0):
    return [clip(GAIN * (t - g)) * speed for t, g in zip(target, grip)] + [gripper]


def reach(o):
    return towards(o[0:3], o[-3:], 0.0)


def push(o):
    grip, obj, goal = o[0:3], o[3:6], o[-3:]
    dx, dy = goal[0] - obj[0], goal[1] - obj[1]
    norm = math.hypot(dx, dy)
    if norm < 0.02:
        return [0.0, 0.0, 0.0, -1.0]  # there: keep still (success is judged at the end)
    ux, uy = dx / norm, dy / norm
    # The grip relative to the block, along the push direction and across it.
    rx, ry = grip[0] - obj[0], grip[1] - obj[1]
    along, across = rx * ux + ry * uy, -rx * uy + ry * ux
    low = obj[2]
    behind = along < -(BLOCK_HALF + 0.005) and abs(across) < 0.02
    if behind and grip[2] < low + 0.02:
        # Push through the block's centre toward the goal, slowly enough to keep it in line.
        target = [goal[0] - ux * (BLOCK_HALF + 0.01), goal[1] - uy * (BLOCK_HALF + 0.01), low]
        return towards(grip, target, -1.0, speed=PUSH_SPEED)
    pre = [obj[0] - ux * (BLOCK_HALF + 0.04), obj[1] - uy * (BLOCK_HALF + 0.04)]
    if math.hypot(grip[0] - pre[0], grip[1] - pre[1]) < 0.01:
        return towards(grip, pre + [low], -1.0)
    if grip[2] < low + 0.05:
        return towards(grip, [grip[0], grip[1], low + 0.06], -1.0)  # up first, clear of the block
    # Travel above the block's height, then come down behind it.
    return towards(grip, pre + [low + 0.06], -1.0)


def pick_and_place(o):
    grip, obj, goal, fingers = o[0:3], o[3:6], o[-3:], o[9] + o[10]
    rel = [b - g for b, g in zip(obj, grip)]
    xy = math.hypot(rel[0], rel[1])
    if xy < 0.01 and abs(rel[2]) < 0.012:
        if fingers < 2 * BLOCK_HALF + 0.004:
            return towards(grip, goal, -1.0)  # held: carry it to the goal
        return [0.0, 0.0, 0.0, -1.0]  # around it: close
    if xy < 0.01:
        return towards(grip, obj, 1.0)  # above it: come down, open
    return towards(grip, [obj[0], obj[1], obj[2] + 0.06], 1.0)


RULES = {"reach": reach, "push": push, "pick-and-place": pick_and_place}


def main():
    if len(sys.argv) != 2 or sys.argv[1] not in RULES:
        sys.exit(f"usage: fetch_expert.py {'|'.join(RULES)}")
    rule = RULES[sys.argv[1]]
    for line in sys.stdin:
        query = json.loads(line)
        sys.stdout.write(json.dumps({"action": rule(query["expert_obs"])}) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
