"""Serve a Gymnasium environment to qe-dagger over the env protocol (JSON lines on stdin/stdout).

    python3 python/gym_env.py ENV_ID [--keys K1,K2,...] [--expert-keys K1,...]
                              [--kwargs JSON] [--success-key is_success] [--compact] [--render]

writes one hello line (the protocol version and the spaces), then answers each request line:
`{"op": "reset", "seed": S}` with `{"obs": [...]}` and `{"op": "step", "action": A}` with
`{"obs": [...], "reward": R, "terminated": T, "truncated": U, "success": F}`. A run config uses
it as `"env": {"cmd": "python3 python/gym_env.py CartPole-v1"}`; `docs/EXTERNAL.md` is the
protocol's reference.

- Dict observations (Fetch-style goal dicts) are flattened by `--keys`, in that order: the
  learner sees the concatenation of those entries, each flattened.
- `--expert-keys` gives the expert another view (say, the privileged `observation` alone), sent
  as `expert_obs`; without it the expert sees what the learner sees.
- `--success-key` names the `info` entry that says the task is solved (default `is_success`,
  absent: no success flag).
- `--kwargs` is passed to `gymnasium.make` (e.g. '{"continuous": true}').
- `--render` makes the env with `render_mode="rgb_array"` and answers `{"op": "render"}` with its
  frame (`{"width": W, "height": H, "rgb": <compact u8 array>}`), for `cargo xtask render`.
- `--compact` sends observations as compact arrays (`qe_jsonl.py`): the bytes of uint8 spaces
  (a stack of four 84 x 84 frames: 38 KB of base64, 3 to 4 times less than as numbers), the
  float32 bytes of any other. The values are the same as without it.

Non-finite values are sent as `null`, which qe-dagger refuses with an error naming the step and
the value, rather than learning from them. Anything the env prints goes to stderr, so stdout
carries only the protocol.
"""

import argparse
import json
import math
import sys

import qe_jsonl

PROTOCOL = 1


def fail(message):
    print(f"gym_env.py: {message}", file=sys.stderr)
    sys.exit(2)


def number(x):
    """A finite float for JSON, or None (an infinite bound, or a value the Rust side refuses)."""
    x = float(x)
    return x if math.isfinite(x) else None


def box_json(space):
    import numpy as np

    low = np.asarray(space.low, dtype=np.float64).ravel()
    high = np.asarray(space.high, dtype=np.float64).ravel()
    return {
        "shape": [int(d) for d in space.shape],
        "low": [number(x) for x in low],
        "high": [number(x) for x in high],
    }


def flat_box_json(spaces):
    """One flat box of the concatenated boxes."""
    shape, low, high = 0, [], []
    for s in spaces:
        j = box_json(s)
        shape += len(j["low"])
        low += j["low"]
        high += j["high"]
    return {"shape": [shape], "low": low, "high": high}


class Observations:
    """How a raw observation becomes the learner's (and the expert's) flat values."""

    def __init__(self, space, keys, expert_keys, compact):
        import gymnasium
        import numpy as np

        self.keys, self.expert_keys, self.compact = keys, expert_keys, compact
        if isinstance(space, gymnasium.spaces.Dict):
            if not keys:
                fail(f"the observation space is a Dict with keys {list(space.spaces)}: give --keys, in order")
            for k in keys + (expert_keys or []):
                if k not in space.spaces:
                    fail(f"--keys/--expert-keys: `{k}` is not one of {list(space.spaces)}")
                if not isinstance(space.spaces[k], gymnasium.spaces.Box):
                    fail(f"observation entry `{k}` is {space.spaces[k]}, not a Box")
            self.space = flat_box_json([space.spaces[k] for k in keys])
            self.expert_space = flat_box_json([space.spaces[k] for k in expert_keys]) if expert_keys else None
        elif isinstance(space, gymnasium.spaces.Box):
            if keys or expert_keys:
                fail("--keys and --expert-keys are for Dict observation spaces; this one is a Box")
            self.space = box_json(space)
            self.expert_space = None
        else:
            fail(f"the observation space {space} is neither a Box nor a Dict of Boxes")
        # Compact arrays: the bytes of uint8 spaces, float32 otherwise.
        parts = [space.spaces[k] for k in keys] if keys else [space]
        expert_parts = [space.spaces[k] for k in expert_keys] if expert_keys else parts

        def dtype(spaces):
            return "u8" if all(s.dtype == np.uint8 for s in spaces) else "f32"

        self.dtype, self.expert_dtype = dtype(parts), dtype(expert_parts)

    def values(self, obs, keys, dtype):
        import numpy as np

        if keys:
            parts = [np.asarray(obs[k], dtype=np.float32).ravel() for k in keys]
            flat = np.concatenate(parts)
        else:
            flat = np.asarray(obs, dtype=np.float32).ravel()
        if not self.compact:
            return [number(x) for x in flat.tolist()]
        if dtype == "u8":
            return qe_jsonl.compact_bytes(flat.astype(np.uint8).tobytes(), "u8")
        # Non-finite values travel as they are; the Rust side refuses them with their index.
        return qe_jsonl.compact_bytes(flat.astype("<f4").tobytes(), "f32")

    def reply(self, obs):
        out = {"obs": self.values(obs, self.keys, self.dtype)}
        if self.expert_keys:
            out["expert_obs"] = self.values(obs, self.expert_keys, self.expert_dtype)
        return out


def action_space_json(space):
    import gymnasium

    if isinstance(space, gymnasium.spaces.Discrete):
        if int(space.start) != 0:
            fail(f"the action space {space} starts at {space.start}; the protocol's discrete actions start at 0")
        return {"n": int(space.n)}
    if isinstance(space, gymnasium.spaces.Box):
        return box_json(space)
    fail(f"the action space {space} is neither Discrete nor Box")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("env_id")
    parser.add_argument("--keys", default="", help="Dict observations: the entries the learner sees, in order")
    parser.add_argument("--expert-keys", default="", help="Dict observations: the entries the expert sees")
    parser.add_argument("--kwargs", default="{}", help="JSON object of gymnasium.make keyword arguments")
    parser.add_argument("--success-key", default="is_success", help="the info entry that flags success")
    parser.add_argument("--compact", action="store_true", help="observations as base64 arrays, not lists")
    parser.add_argument("--render", action="store_true", help="answer render requests with rgb_array frames")
    args = parser.parse_args()

    protocol_out = sys.stdout
    sys.stdout = sys.stderr  # whatever the env prints must not reach the protocol's stream

    try:
        import gymnasium
        import numpy as np
    except ImportError as e:
        fail(f"{e}: install gymnasium (pip install -r python/requirements.txt)")
    try:
        kwargs = json.loads(args.kwargs)
        assert isinstance(kwargs, dict)
    except (ValueError, AssertionError):
        fail(f"--kwargs {args.kwargs!r} is not a JSON object")
    if args.render:
        kwargs["render_mode"] = "rgb_array"
    env = gymnasium.make(args.env_id, **kwargs)
    keys = [k for k in args.keys.split(",") if k]
    expert_keys = [k for k in args.expert_keys.split(",") if k]
    obs_map = Observations(env.observation_space, keys, expert_keys, args.compact)
    action_space = env.action_space

    def send(message):
        protocol_out.write(json.dumps(message, allow_nan=False, separators=(",", ":")) + "\n")
        protocol_out.flush()

    hello = {
        "protocol": PROTOCOL,
        "observation_space": obs_map.space,
        "action_space": action_space_json(action_space),
    }
    if obs_map.expert_space is not None:
        hello["expert_obs_shape"] = obs_map.expert_space["shape"]
    if args.render:
        hello["render"] = True
    send(hello)

    for line in sys.stdin:
        request = json.loads(line)
        op = request.get("op")
        if op == "reset":
            obs, _info = env.reset(seed=int(request["seed"]))
            send(obs_map.reply(obs))
        elif op == "step":
            a = request["action"]
            if isinstance(action_space, gymnasium.spaces.Discrete):
                action = int(a)
            else:
                action = np.asarray(a, dtype=action_space.dtype).reshape(action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            reply = obs_map.reply(obs)
            reply["reward"] = number(reward)
            reply["terminated"] = bool(terminated)
            reply["truncated"] = bool(truncated)
            success = info.get(args.success_key)
            reply["success"] = None if success is None else bool(success)
            send(reply)
        elif op == "render" and args.render:
            frame = np.ascontiguousarray(env.render(), dtype=np.uint8)
            if frame.ndim != 3 or frame.shape[2] != 3:
                fail(f"env.render() gave an array of shape {frame.shape}, not height x width x 3")
            rgb = qe_jsonl.compact_bytes(frame.tobytes(), "u8")
            send({"width": int(frame.shape[1]), "height": int(frame.shape[0]), "rgb": rgb})
        else:
            fail(f"unknown request {line.strip()!r}: expected op `reset` or `step`" + (" or `render`" if args.render else ""))
    env.close()


if __name__ == "__main__":
    main()
