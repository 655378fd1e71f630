"""Rebuild a qe-dagger learner from its safetensors export and act with it.

    python python/rebuild_policy.py POLICY.safetensors STATES.json [--torch]

reads the weights and the `NetConfig` that `cargo xtask run` writes next to `learner.bin`
(`policy.safetensors`), rebuilds the MLP (numpy; PyTorch with --torch) and prints, as JSON, the
greedy action of the deterministic net for each state in STATES.json (a list of lists of
floats): the argmax of the logits for a categorical head, `max_action * tanh(mean)` for a
Gaussian one. Only numpy is needed; the file is parsed here (8-byte header length, a JSON
header, raw little-endian tensors), so the `safetensors` package is not.
"""

import json
import struct
import sys

import numpy as np


def read_safetensors(path):
    """The tensors (name -> float32 array) and the metadata of a safetensors file."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    metadata = header.pop("__metadata__", {})
    body = data[8 + n :]
    tensors = {}
    for name, info in header.items():
        if info["dtype"] != "F32":
            raise ValueError(f"{name}: dtype {info['dtype']}, expected F32")
        start, end = info["data_offsets"]
        tensors[name] = np.frombuffer(body[start:end], dtype="<f4").reshape(info["shape"])
    return tensors, metadata


def numpy_policy(tensors, config):
    """A function from a batch of states [n, d] to greedy actions, in numpy."""
    if config["trunk"]["kind"] != "mlp":
        raise ValueError("this example rebuilds MLP trunks only")
    hidden = len(config["trunk"]["hidden"])

    def act(x):
        h = np.asarray(x, dtype=np.float32)
        for i in range(hidden):
            h = np.maximum(h @ tensors[f"trunk.{i}.weight"] + tensors[f"trunk.{i}.bias"], 0.0)
        out = h @ tensors["head.weight"] + tensors["head.bias"]
        head = config["head"]
        if head["kind"] == "categorical":
            return out.argmax(axis=1).tolist()
        return (np.tanh(out) * np.asarray(head["max_action"], dtype=np.float32)).tolist()

    return act


def torch_policy(tensors, config):
    """The same net as a torch.nn.Sequential (Linear weights are the transposes of ours)."""
    import torch

    layers = []
    for i, _ in enumerate(config["trunk"]["hidden"]):
        w = torch.from_numpy(tensors[f"trunk.{i}.weight"].T.copy())
        lin = torch.nn.Linear(w.shape[1], w.shape[0])
        lin.weight.data, lin.bias.data = w, torch.from_numpy(tensors[f"trunk.{i}.bias"].copy())
        layers += [lin, torch.nn.ReLU()]
    w = torch.from_numpy(tensors["head.weight"].T.copy())
    head = torch.nn.Linear(w.shape[1], w.shape[0])
    head.weight.data, head.bias.data = w, torch.from_numpy(tensors["head.bias"].copy())
    net = torch.nn.Sequential(*layers, head).eval()

    def act(x):
        with torch.no_grad():
            out = net(torch.tensor(x, dtype=torch.float32))
        if config["head"]["kind"] == "categorical":
            return out.argmax(dim=1).tolist()
        return (torch.tanh(out) * torch.tensor(config["head"]["max_action"])).tolist()

    return act


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    tensors, metadata = read_safetensors(argv[1])
    config = json.loads(metadata["net_config"])
    with open(argv[2]) as f:
        states = json.load(f)
    policy = torch_policy if "--torch" in argv else numpy_policy
    print(json.dumps(policy(tensors, config)(states)))


if __name__ == "__main__":
    main(sys.argv)
