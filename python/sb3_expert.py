"""Serve a Stable-Baselines3 policy as qe-dagger's expert (the expert protocol, JSON lines).

    python3 python/sb3_expert.py MODEL [--algo auto|PPO|A2C|DQN|SAC|TD3|DDPG] [--keys K1,K2,...]
                                 [--vec-normalize FILE] [--stochastic] [--device cpu]

MODEL is an SB3 `.zip` (`model.save(...)`), or `hf:ORG/REPO` / `hf:ORG/REPO/FILE.zip` for a model
on the Hugging Face Hub (downloaded with `huggingface_hub`, which must be installed; a repo with
one `.zip` needs no FILE). Each query's `expert_obs` is reshaped to the model's observation
space (its dtype too: uint8 pixels must be sent as their bytes, which `gym_env.py` does), and
the answer is `model.predict(obs, deterministic=True)`: an int for a Discrete action space, a
list of floats for a Box. A batch (`"batch": true` in the run config) is one `predict` call.

- `--keys` rebuilds a Dict observation space from the flat values, in the order the env
  program flattened them (`gym_env.py --keys`, `--expert-keys`).
- `--vec-normalize` applies the observation normalisation saved with the model
  (`VecNormalize.save`, the `vec_normalize.pkl` of RL Zoo models).
- `--algo auto` (default) tries the algorithms in the order above and keeps the first that loads.

A run config uses it as `"expert": {"cmd": ".venv/bin/python python/sb3_expert.py ppo-cartpole.zip",
"batch": true, "encoding": "compact", "timeout_s": 30}`. Install: `pip install -r
python/requirements-sb3.txt` (torch and stable-baselines3, several GB). Errors in loading go to
stderr and exit with status 2, which the run quotes.
"""

import argparse
import os
import pickle
import sys

import qe_jsonl

ALGOS = ("PPO", "A2C", "DQN", "SAC", "TD3", "DDPG")


def fail(message):
    print(f"sb3_expert.py: {message}", file=sys.stderr)
    sys.exit(2)


def model_path(spec):
    """A local path for MODEL, downloading `hf:` models."""
    if not spec.startswith("hf:"):
        if not os.path.exists(spec):
            fail(f"no model file {spec}")
        return spec
    try:
        import huggingface_hub
    except ImportError:
        fail("hf: models need huggingface_hub (pip install huggingface_hub)")
    parts = spec[3:].split("/")
    if len(parts) < 2:
        fail(f"{spec}: expected hf:ORG/REPO or hf:ORG/REPO/FILE.zip")
    repo = "/".join(parts[:2])
    if len(parts) > 2:
        filename = "/".join(parts[2:])
    else:
        zips = [f for f in huggingface_hub.list_repo_files(repo) if f.endswith(".zip")]
        if len(zips) != 1:
            fail(f"{repo} holds {len(zips)} .zip files ({zips}): name one, hf:{repo}/FILE.zip")
        filename = zips[0]
    return huggingface_hub.hf_hub_download(repo_id=repo, filename=filename)


def load(path, algo, device):
    import stable_baselines3

    names = ALGOS if algo == "auto" else (algo,)
    errors = []
    for name in names:
        cls = getattr(stable_baselines3, name, None)
        if cls is None:
            fail(f"--algo {name}: not an algorithm of stable_baselines3 ({', '.join(ALGOS)})")
        try:
            return cls.load(path, device=device)
        except Exception as e:  # noqa: BLE001 - each algorithm's own refusal, reported together
            errors.append(f"{name}: {type(e).__name__}: {e}")
    fail(f"cannot load {path}: " + " | ".join(errors))


class Observations:
    """Flat expert_obs values back into the model's observation space."""

    def __init__(self, space, keys):
        import gymnasium
        import numpy as np

        self.np = np
        if isinstance(space, gymnasium.spaces.Dict):
            if not keys:
                fail(f"the model's observations are a Dict with keys {list(space.spaces)}: give --keys, in order")
            missing = [k for k in keys if k not in space.spaces]
            if missing:
                fail(f"--keys {missing} are not in the model's observation space {list(space.spaces)}")
            self.parts = [(k, space.spaces[k].shape, space.spaces[k].dtype) for k in keys]
        elif isinstance(space, gymnasium.spaces.Box):
            if keys:
                fail("--keys is for models with a Dict observation space; this one is a Box")
            self.parts = [(None, space.shape, space.dtype)]
        else:
            fail(f"the model's observation space {space} is neither a Box nor a Dict of Boxes")
        self.size = sum(int(np.prod(shape)) for _, shape, _ in self.parts)

    def batch(self, states):
        """The model's observations for a list of flat value lists, stacked."""
        np = self.np
        flat = np.asarray(states, dtype=np.float64)
        if flat.ndim != 2 or flat.shape[1] != self.size:
            fail(f"expert_obs has {flat.shape[-1]} values; the model's observation space needs {self.size}")
        out, start = {}, 0
        for key, shape, dtype in self.parts:
            n = int(np.prod(shape))
            part = flat[:, start : start + n].reshape((len(states),) + tuple(shape)).astype(dtype)
            start += n
            if key is None:
                return part
            out[key] = part
        return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", help="an SB3 .zip, or hf:ORG/REPO[/FILE.zip]")
    parser.add_argument("--algo", default="auto", help="the model's algorithm (default: the first that loads)")
    parser.add_argument("--keys", default="", help="Dict observation spaces: the entries, in order")
    parser.add_argument("--vec-normalize", default=None, help="a VecNormalize.save file of the model")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mode")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    protocol_out = sys.stdout
    sys.stdout = sys.stderr  # whatever the libraries print must not reach the protocol's stream
    try:
        import gymnasium
        import numpy as np
        import stable_baselines3  # noqa: F401 - checked here for a clear message
    except ImportError as e:
        fail(f"{e}: install torch and stable-baselines3 (pip install -r python/requirements-sb3.txt)")

    model = load(model_path(args.model), args.algo, args.device)
    observations = Observations(model.observation_space, [k for k in args.keys.split(",") if k])
    normalize = None
    if args.vec_normalize:
        with open(args.vec_normalize, "rb") as f:
            normalize = pickle.load(f)
    discrete = isinstance(model.action_space, gymnasium.spaces.Discrete)

    for query in qe_jsonl.queries(sys.stdin):
        obs = observations.batch([s["expert_obs"] for s in query.states])
        if normalize is not None:
            obs = normalize.normalize_obs(obs)
        actions, _ = model.predict(obs, deterministic=not args.stochastic)
        actions = np.asarray(actions)
        if discrete:
            answers = [int(a) for a in actions.reshape(len(query.states))]
        else:
            answers = [[float(x) for x in a.ravel()] for a in actions.reshape(len(query.states), -1)]
        protocol_out.write(qe_jsonl.answer(query, answers))
        protocol_out.flush()


if __name__ == "__main__":
    main()
