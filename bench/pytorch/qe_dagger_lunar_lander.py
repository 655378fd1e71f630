"""The PyTorch + Gymnasium reference run that issue 12 times qe-dagger against.

    bench/pytorch/.venv/bin/python bench/pytorch/qe_dagger_lunar_lander.py [--labels 800] [--seed 0] [--json]

QE-DAgger with uniform selection on Gymnasium's LunarLander-v3 (Box2D, discrete actions), the
same protocol as `bench/pytorch/lunar_lander_800.json` runs in qe-dagger:

- the learner drives every roll-out (beta = 0); one roll-out episode per iteration; one state
  of it, drawn uniformly, is labelled by Gymnasium's own LunarLander heuristic
  (`gymnasium.envs.box2d.lunar_lander.heuristic`, what our built-in expert ports); 800
  iterations, so 800 labels;
- the learner: an MLP 8-16-16-16-4 with ReLU, MC dropout 0.05 on the inputs of the layers after
  the first, PyTorch's default init; roll-out actions are the argmax of the mean of 32 dropout
  passes (one forward of 32 rows), as the original does in pool mode; evaluation actions the
  deterministic net's argmax;
- each update: 20 Adam steps (lr 1e-3) of shuffled minibatches of at most 64 labels, epoch
  after epoch, on the summed cross-entropy plus 1e-4 / 2 times the weights' squared norm, the
  gradient clipped to norm 10;
- evaluation: 20 episodes on held-out seeds after iterations 1, 400 and 800.

It prints the loop's seconds (roll-outs, labels, training and evaluation: everything after
imports and env creation), the env steps taken and the evaluation returns; `--json` prints them
as one JSON object. One thread (`torch.set_num_threads(1)`), as qe-dagger runs one.
"""

import argparse
import json
import sys
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--labels", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    started = time.perf_counter()
    import gymnasium
    import numpy as np
    import torch
    from gymnasium.envs.box2d.lunar_lander import heuristic
    from lunar_net import LunarNet

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    env = gymnasium.make("LunarLander-v3")
    imported = time.perf_counter()

    net = LunarNet()
    optim = torch.optim.Adam(net.parameters(), lr=1e-3)

    def act_rollout(obs):
        with torch.no_grad():
            x = torch.as_tensor(obs, dtype=torch.float32).expand(32, 8)
            probs = torch.softmax(net(x, dropout=True), dim=1).mean(0)
            return int(probs.argmax())

    def act_eval(obs):
        with torch.no_grad():
            return int(net(torch.as_tensor(obs, dtype=torch.float32)[None], dropout=False).argmax())

    def episode(seed, act):
        obs, _ = env.reset(seed=seed)
        states, total, steps = [], 0.0, 0
        while True:
            states.append(obs)
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += reward
            steps += 1
            if terminated or truncated:
                return states, total, steps

    xs, ys = [], []
    env_steps, evaluations = 0, []
    eval_at = {1, args.labels // 2, args.labels}
    for it in range(1, args.labels + 1):
        states, _, steps = episode(int(rng.integers(2**31)), act_rollout)
        env_steps += steps
        s = states[int(rng.integers(len(states)))]
        xs.append(s)
        ys.append(heuristic(env.unwrapped, s))
        x_all = torch.as_tensor(np.asarray(xs), dtype=torch.float32)
        y_all = torch.as_tensor(ys, dtype=torch.long)
        taken = 0
        while taken < 20:
            order = torch.as_tensor(rng.permutation(len(xs)))
            for batch in order.split(64):
                if taken == 20:
                    break
                logits = net(x_all[batch], dropout=True)
                loss = torch.nn.functional.cross_entropy(logits, y_all[batch], reduction="sum")
                loss = loss + 0.5e-4 * sum((p * p).sum() for n, p in net.named_parameters() if n.endswith("weight"))
                optim.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
                optim.step()
                taken += 1
        if it in eval_at:
            returns = []
            for k in range(args.eval_episodes):
                _, total, steps = episode(10**9 + 1000 * it + k, act_eval)
                returns.append(total)
                env_steps += steps
            evaluations.append({"iteration": it, "mean_return": float(np.mean(returns))})
    finished = time.perf_counter()
    out = {
        "labels": args.labels,
        "loop_s": finished - imported,
        "startup_s": imported - started,
        "env_steps": env_steps,
        "evaluations": evaluations,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"PyTorch {out['torch']} + Gymnasium {out['gymnasium']}: {args.labels} labels in {out['loop_s']:.2f} s "
            f"(startup {out['startup_s']:.2f} s), {env_steps} env steps; evaluations "
            + ", ".join(f"{e['iteration']}: {e['mean_return']:.1f}" for e in evaluations)
        )


if __name__ == "__main__":
    sys.exit(main())
