"""PyTorch's side of the net figures that `cargo bench -p il-nets --profile dev --bench nets` times.

    bench/pytorch/.venv/bin/python bench/pytorch/nets.py [--rounds 15] [--json]

The same two learners as the Rust bench (the thesis's, as `data/experiments` defines them), the
same shapes, minibatch, dropout, loss and optimiser, written as a PyTorch user would write them:

- LunarLander: an MLP 8-16-16-16-4 with ReLU, MC dropout 0.05 on the inputs of the layers after
  the first, cross-entropy summed over the minibatch plus 1e-4 / 2 times the weights' squared
  norm, each parameter's gradient clipped to norm 10, Adam (lr 1e-3).
- Fetch: an MLP 28-256-256-256 with a mean head (4, `tanh`) and a log-variance head (4),
  concrete dropout (Gal et al.: temperature 0.1, eps 1e-7, initial rate 0.1, length scale
  5e-7) on the input of each of the five dense layers, the heteroscedastic loss (the
  log-variance bounded below by -10 in the smooth form the Rust learner uses), the concrete
  regulariser once per action dimension, each gradient clipped to norm 50, Adam (lr 1e-3).

Figures, each the median of `--rounds` rounds of calls (about 20 ms of calls a round):

- train step: one Adam step on a minibatch of 32 (forward, loss, backward, clipping, update);
- committee: 32 states x 32 dropout passes in one forward of 1024 rows, under `no_grad`: the
  class probabilities' mean (LunarLander), the means and log-variances (Fetch); for Fetch also
  the same forward with plain Bernoulli dropout (rate 0.1) in place of concrete dropout's
  relaxed masks, the kind of net the issue's 7.2 ms reference timed;
- act: one greedy action as the thesis's learners act in roll-outs (the mean of 32 dropout
  passes, one forward of 32 rows), and at evaluation (one row: the deterministic net with MC
  dropout, one stochastic pass with concrete dropout, as the original's rules and ours).

One thread (`torch.set_num_threads(1)`), as the Rust bench runs one. Prints a Markdown table
(`--json`: one JSON object).
"""

import argparse
import json
import math
import statistics
import sys
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch
    from lunar_net import LunarNet

    torch.set_num_threads(1)
    torch.manual_seed(0)

    def median_seconds(call):
        start = time.perf_counter()
        call()
        once = time.perf_counter() - start
        reps = max(1, min(1000, int(0.02 / max(once, 1e-9))))
        times = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            for _ in range(reps):
                call()
            times.append((time.perf_counter() - start) / reps)
        return statistics.median(times)

    # Fetch's learner: concrete dropout before every dense layer, two heads.
    temperature, eps, length_scale, n_total, log_var_min = 0.1, 1e-7, 5e-7, 1000, -10.0

    class Fetch(torch.nn.Module):
        def __init__(self):
            super().__init__()
            widths = [28, 256, 256, 256]
            self.trunk = torch.nn.ModuleList([torch.nn.Linear(a, b) for a, b in zip(widths, widths[1:])])
            self.mean = torch.nn.Linear(256, 4)
            self.log_var = torch.nn.Linear(256, 4)
            logit = math.log(0.1 / 0.9)
            self.p_logits = torch.nn.Parameter(torch.full((5,), logit))

        def dense(self):
            return list(self.trunk) + [self.mean, self.log_var]

        def relaxed(self, x, i, bernoulli):
            if bernoulli:
                return torch.nn.functional.dropout(x, 0.1, training=True)
            p = torch.sigmoid(self.p_logits[i])
            u = torch.rand_like(x)
            z = torch.log(u + eps) - torch.log(1 - u + eps)
            drop = torch.sigmoid((torch.log(p + eps) - torch.log(1 - p + eps) + z) / temperature)
            return x * (1 - drop) / (1 - p)

        def forward(self, x, dropout, bernoulli=False):
            for i, layer in enumerate(self.trunk):
                if dropout:
                    x = self.relaxed(x, i, bernoulli)
                x = torch.relu(layer(x))
            heads = []
            for i, layer in ((3, self.mean), (4, self.log_var)):
                heads.append(layer(self.relaxed(x, i, bernoulli) if dropout else x))
            mean = torch.tanh(heads[0])
            u = heads[1] - log_var_min
            log_var = torch.sqrt(u * u + 1) + (log_var_min - 1)
            return mean, log_var

        def regulariser(self):
            total = 0.0
            for i, layer in enumerate(self.dense()):
                p = torch.sigmoid(self.p_logits[i])
                k = layer.in_features
                weight = length_scale**2 / n_total * (layer.weight**2).sum() / (1 - p)
                entropy = 2.0 / n_total * k * (p * torch.log(p) + (1 - p) * torch.log(1 - p))
                total = total + weight + entropy
            return 4 * total

    def clip_each(parameters, max_norm):
        for p in parameters:
            torch.nn.utils.clip_grad_norm_([p], max_norm)

    lunar, fetch = LunarNet(), Fetch()
    lunar_optim = torch.optim.Adam(lunar.parameters(), lr=1e-3)
    fetch_optim = torch.optim.Adam(fetch.parameters(), lr=1e-3)
    lx, ly = torch.rand(32, 8) * 2 - 1, torch.arange(32) % 4
    fx, fy = torch.rand(32, 28) * 2 - 1, torch.rand(32, 4) * 2 - 1

    def lunar_step():
        logits = lunar(lx, dropout=True)
        loss = torch.nn.functional.cross_entropy(logits, ly, reduction="sum")
        loss = loss + 0.5e-4 * sum((layer.weight**2).sum() for layer in lunar.layers)
        lunar_optim.zero_grad()
        loss.backward()
        clip_each(lunar.parameters(), 10.0)
        lunar_optim.step()

    def fetch_step():
        mean, log_var = fetch(fx, dropout=True)
        data = (torch.exp(-log_var) * (fy - mean) ** 2 + log_var).sum(1).mean()
        loss = data + fetch.regulariser()
        fetch_optim.zero_grad()
        loss.backward()
        clip_each(fetch.parameters(), 50.0)
        fetch_optim.step()

    lunar_states = (torch.rand(32, 8) * 2 - 1).repeat_interleave(32, 0)
    fetch_states = (torch.rand(32, 28) * 2 - 1).repeat_interleave(32, 0)

    def lunar_committee():
        with torch.no_grad():
            return torch.softmax(lunar(lunar_states, dropout=True), dim=1).view(32, 32, 4).mean(1)

    def fetch_committee(bernoulli):
        with torch.no_grad():
            mean, log_var = fetch(fetch_states, dropout=True, bernoulli=bernoulli)
            return mean.view(32, 32, 4).mean(1), log_var.view(32, 32, 4).mean(1)

    lunar_obs, fetch_obs = torch.full((8,), 0.1), torch.full((28,), 0.1)

    def lunar_act():
        with torch.no_grad():
            x = lunar_obs.expand(32, 8)
            return int(torch.softmax(lunar(x, dropout=True), dim=1).mean(0).argmax())

    def lunar_act_eval():
        with torch.no_grad():
            return int(lunar(lunar_obs[None], dropout=False).argmax())

    def fetch_act():
        with torch.no_grad():
            mean, _ = fetch(fetch_obs.expand(32, 28), dropout=True)
            return mean.mean(0).tolist()

    def fetch_act_eval():
        with torch.no_grad():
            mean, _ = fetch(fetch_obs[None], dropout=True)
            return mean[0].tolist()

    cases = [
        ("train step, batch 32", "LunarLander", lunar_step),
        ("committee, 32 x T=32", "LunarLander", lunar_committee),
        ("act, 32 passes", "LunarLander", lunar_act),
        ("act at evaluation (1 row)", "LunarLander", lunar_act_eval),
        ("train step, batch 32", "Fetch, concrete", fetch_step),
        ("committee, 32 x T=32", "Fetch, concrete", lambda: fetch_committee(False)),
        ("committee, 32 x T=32", "Fetch, plain dropout 0.1", lambda: fetch_committee(True)),
        ("act, 32 passes", "Fetch, concrete", fetch_act),
        ("act at evaluation (1 row)", "Fetch, concrete", fetch_act_eval),
    ]
    rows = [{"bench": b, "net": n, "seconds": median_seconds(f)} for b, n, f in cases]
    if args.json:
        print(json.dumps({"torch": torch.__version__, "rounds": args.rounds, "figures": rows}))
        return
    print(f"PyTorch {torch.__version__}, one thread, medians of {args.rounds} rounds:\n")
    print("| bench | net | PyTorch |")
    print("| --- | --- | --- |")
    for r in rows:
        s = r["seconds"]
        shown = f"{s * 1e3:.2f} ms" if s >= 1e-3 else f"{s * 1e6:.1f} µs"
        print(f"| {r['bench']} | {r['net']} | {shown} |")


if __name__ == "__main__":
    sys.exit(main())
