#!/usr/bin/env python3
"""A tiny external expert for qe-dagger: Gymnasium's LunarLander heuristic over JSON lines.

Reads one query per line on stdin, {"obs": [...], "expert_obs": [...]}, and answers one line on
stdout, {"action": 2} (default, discrete) or {"action": [main, side]} (with --continuous);
batches and compact arrays are read through python/qe_jsonl.py. Standard library only. Arithmetic is rounded to float32 after every operation, as the original
evaluates the heuristic on a float32 array, so the answers match il-envs' LunarLanderHeuristic exactly.

    cargo xtask expert-eval --env lunar-lander --episodes 5 --seed 0 \
        --expert-cmd "python3 examples/lunar_lander_expert.py"
"""

import os
import struct
import sys

# python/qe_jsonl.py reads every form of query: one state or a batch, lists or compact arrays.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import qe_jsonl  # noqa: E402


def f32(x):
    return struct.unpack("f", struct.pack("f", x))[0]


def clip(x, lo, hi):
    return max(lo, min(hi, x))


def heuristic(s, continuous):
    s = [f32(v) for v in s]
    angle_targ = clip(f32(f32(s[0] * 0.5) + f32(s[2] * 1.0)), -0.4, 0.4)
    hover_targ = f32(0.55 * abs(s[0]))
    angle_todo = f32(f32(f32(angle_targ - s[4]) * 0.5) - f32(s[5] * 1.0))
    hover_todo = f32(f32(f32(hover_targ - s[1]) * 0.5) - f32(s[3] * 0.5))
    if s[6] != 0.0 or s[7] != 0.0:
        angle_todo = 0.0
        hover_todo = f32(-s[3] * 0.5)
    if continuous:
        return [clip(f32(f32(hover_todo * 20.0) - 1.0), -1.0, 1.0), clip(f32(-angle_todo * 20.0), -1.0, 1.0)]
    if hover_todo > abs(angle_todo) and hover_todo > 0.05:
        return 2
    if angle_todo < -0.05:
        return 3
    if angle_todo > 0.05:
        return 1
    return 0


def main():
    continuous = "--continuous" in sys.argv[1:]
    for query in qe_jsonl.queries(sys.stdin):
        answers = []
        for state in query.states:
            s = state["expert_obs"]
            if len(s) != 8:
                print(f"expected 8 values in expert_obs, got {len(s)}", file=sys.stderr)
                sys.exit(2)
            answers.append(heuristic(s, continuous))
        sys.stdout.write(qe_jsonl.answer(query, answers))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
