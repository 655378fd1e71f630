"""The values of qe-dagger's JSON-lines protocols, for Python programs (standard library only).

An observation travels as a list of numbers or as a compact array (`docs/EXTERNAL.md`):

    {"dtype": "f32", "b64": "..."}                  little-endian float32 values
    {"dtype": "u8", "b64": "...", "divisor": 255}   one byte per value, read as byte / divisor

`values(v)` reads either form; `compact(values, dtype)` (or `compact_bytes(raw, dtype)` for
numpy's bytes) writes one; `queries(stdin)` reads the
expert protocol's query lines (one state, or a batch of states) and `answer(query, actions)`
writes the reply line. `python/cartpole_expert.py` and `python/sb3_expert.py` use them.
"""

import base64
import json
import struct


def values(v):
    """The float values of a list of numbers or of a compact array."""
    if isinstance(v, list):
        return [float(x) for x in v]
    if not isinstance(v, dict):
        raise ValueError(f"neither a list of numbers nor a compact array: {v!r}")
    raw = base64.b64decode(v["b64"], validate=True)
    if v.get("dtype") == "f32":
        if len(raw) % 4:
            raise ValueError(f"an f32 array of {len(raw)} bytes: not a multiple of 4")
        return list(struct.unpack(f"<{len(raw) // 4}f", raw))
    if v.get("dtype") == "u8":
        divisor = v.get("divisor", 1)
        # In float64; rounded to float32 it is the learner's value, byte / divisor in float32.
        return [b / divisor for b in raw]
    raise ValueError(f"dtype {v.get('dtype')!r}: must be f32 or u8")


def compact(xs, dtype="f32"):
    """`xs` as a compact array: dtype "f32" (any values, exact for float32 ones) or "u8" (integers
    in 0..255, sent as their bytes, divisor 1)."""
    if dtype == "f32":
        raw = struct.pack(f"<{len(xs)}f", *xs)
    elif dtype == "u8":
        raw = bytes(int(x) for x in xs)
    else:
        raise ValueError(f"dtype {dtype!r}: must be f32 or u8")
    return compact_bytes(raw, dtype)


def compact_bytes(raw, dtype):
    """A compact array of values already laid out as `raw` bytes: little-endian float32 for "f32",
    one byte each for "u8" (numpy's `astype("<f4").tobytes()` or `astype(np.uint8).tobytes()`)."""
    return {"dtype": dtype, "b64": base64.b64encode(raw).decode("ascii")}


class Query:
    """One query line: its states (each a dict with `expert_obs` and, unless the run leaves it
    out, `obs`, as float lists) and whether it was a batch."""

    def __init__(self, line):
        message = json.loads(line)
        self.batch = "batch" in message
        states = message["batch"] if self.batch else [message]
        self.states = [
            {key: values(state[key]) for key in ("obs", "expert_obs") if key in state} for state in states
        ]


def queries(stream):
    """The query lines of `stream` (stdin), read as they come."""
    for line in stream:
        if line.strip():
            yield Query(line)


def answer(query, actions):
    """The reply line to `query`: one action per state (an int, or a list of floats)."""
    if len(actions) != len(query.states):
        raise ValueError(f"{len(actions)} actions for {len(query.states)} states")
    message = {"actions": list(actions)} if query.batch else {"action": actions[0]}
    return json.dumps(message, separators=(",", ":")) + "\n"
