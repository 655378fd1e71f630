"""How a finished run's learner fits its own labels: dead units, saturated means, attenuated errors.

    python python/learner_health.py RUN_DIR [RUN_DIR ...] [--json]

reads `policy.safetensors` (the final learner, see `rebuild_policy.py`) and `labels.npz` (every
label of the run) from each run folder, runs the deterministic net (dropout off) over the labelled
states and prints, for an MLP trunk with a Gaussian head:

- per hidden layer, the units that are zero on every labelled state (dead ReLUs), and the units
  active on a state, on average;
- per action dimension, the median |pre-tanh mean|, the share of states where it exceeds 5 (tanh's
  gradient there is below 2e-4, so a wrong label no longer moves the mean), the mean |error| of
  the mean against the label, the share of errors over 0.5, and the share of those that sit
  saturated;
- for a heteroscedastic head, the mean log-variance where |error| > 0.1 and elsewhere: a learner
  that explains its errors away puts its variance where its errors are;
- the norms of the hidden kernels.

`--json` prints the figures as one JSON object per run instead. Only numpy is needed.
"""

import json
import sys
from pathlib import Path

import numpy as np

from rebuild_policy import read_safetensors

SATURATED = 5.0


def health(run_dir):
    """The figures of one run folder, as a dict."""
    run_dir = Path(run_dir)
    tensors, metadata = read_safetensors(run_dir / "policy.safetensors")
    config = json.loads(metadata["net_config"])
    if config["trunk"]["kind"] != "mlp" or config["head"]["kind"] != "gaussian":
        raise ValueError(f"{run_dir}: this tool reads MLP trunks with a Gaussian head only")
    labels = np.load(run_dir / "labels.npz")
    x, y = labels["obs"].astype(np.float32), labels["actions"].astype(np.float32)
    x = x.reshape(len(x), -1)
    h = x
    dead, active, norms = [], [], []
    for i in range(len(config["trunk"]["hidden"])):
        w = tensors[f"trunk.{i}.weight"]
        h = np.maximum(h @ w + tensors[f"trunk.{i}.bias"], 0.0)
        dead.append(int(((h > 0).sum(axis=0) == 0).sum()))
        active.append(float((h > 0).sum(axis=1).mean()))
        norms.append(float(np.linalg.norm(w)))
    pre = h @ tensors["head.weight"] + tensors["head.bias"]
    max_action = np.asarray(config["head"]["max_action"], dtype=np.float32)
    err = np.abs(max_action * np.tanh(pre) - y)
    big = err > 0.5
    out = {
        "run": str(run_dir),
        "labels": len(x),
        "dead_units": dead,
        "active_units_per_state": active,
        "kernel_norms": norms,
        "median_abs_pre_tanh": np.median(np.abs(pre), axis=0).tolist(),
        "share_saturated": (np.abs(pre) > SATURATED).mean(axis=0).tolist(),
        "mean_abs_error": err.mean(axis=0).tolist(),
        "share_error_over_half": big.mean(axis=0).tolist(),
        "saturated_share_of_those": [
            float((np.abs(pre[big[:, d], d]) > SATURATED).mean()) if big[:, d].any() else None
            for d in range(pre.shape[1])
        ],
    }
    if config["head"].get("loss") == "heteroscedastic":
        m = config["head"].get("log_var_min")
        raw = h @ tensors["log_var.weight"] + tensors["log_var.bias"]
        log_var = raw if m is None else m + np.sqrt((raw - m) ** 2 + 1.0) - 1.0
        wrong = err > 0.1

        def mean_where(mask, d):
            return float(log_var[mask[:, d], d].mean()) if mask[:, d].any() else None

        out["log_var_where_error_over_0.1"] = [mean_where(wrong, d) for d in range(pre.shape[1])]
        out["log_var_elsewhere"] = [mean_where(~wrong, d) for d in range(pre.shape[1])]
    return out


def fmt(values, digits=2):
    return " / ".join("-" if v is None else f"{v:.{digits}f}" for v in values)


def print_text(h):
    print(f"{h['run']}: {h['labels']} labels")
    print(f"  dead units per hidden layer: {h['dead_units']}")
    print(f"  active units per state: {fmt(h['active_units_per_state'], 1)}")
    print(f"  hidden kernel norms: {fmt(h['kernel_norms'], 1)}")
    print(f"  median |pre-tanh mean| per action dim: {fmt(h['median_abs_pre_tanh'], 1)}")
    print(f"  share with |pre-tanh| > {SATURATED:g}: {fmt(h['share_saturated'], 3)}")
    print(f"  mean |error| against the labels: {fmt(h['mean_abs_error'], 3)}")
    print(f"  share of |error| > 0.5: {fmt(h['share_error_over_half'], 3)}, "
          f"of which saturated: {fmt(h['saturated_share_of_those'], 3)}")
    if "log_var_elsewhere" in h:
        print(f"  mean log-variance where |error| > 0.1: {fmt(h['log_var_where_error_over_0.1'])}, "
              f"elsewhere: {fmt(h['log_var_elsewhere'])}")


def main(argv):
    dirs = [a for a in argv[1:] if a != "--json"]
    if not dirs:
        sys.exit(__doc__)
    for d in dirs:
        h = health(d)
        if "--json" in argv:
            print(json.dumps(h))
        else:
            print_text(h)


if __name__ == "__main__":
    main(sys.argv)
