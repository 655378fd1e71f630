"""Times qe-dagger and the PyTorch + Gymnasium reference on the same protocol, back to back.

    python3 bench/pytorch/run.py [--rounds 2] [--labels 800]

Runs, alternately and `--rounds` times each, `cargo xtask run --config
bench/pytorch/lunar_lander_800.json` (the dev profile, as `cargo xtask` runs) and
`bench/pytorch/qe_dagger_lunar_lander.py` in `bench/pytorch/.venv` (made by `setup.sh`), and
prints, for each: the loop's seconds (qe-dagger: the last record's `wall_seconds`; PyTorch:
everything after imports and env creation), the whole process's seconds and its peak memory,
then the ratios of the medians. Then the net figures (`--net-rounds` rounds, alternating): the
table `cargo bench -p il-nets --profile dev --bench nets -- ratios` prints (each figure of ours
beside its floor) and `bench/pytorch/nets.py` (the same nets, batch and dropout on PyTorch),
side by side. Writes both to `docs/SPEED.md` (`--out`). Standard library only.
"""

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def timed(cmd, **kwargs):
    """(stdout, process seconds, peak RSS in MB) of `cmd`."""
    start = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, **kwargs)
    out = p.stdout.read()
    _, status, usage = os.wait4(p.pid, 0)
    seconds = time.perf_counter() - start
    if status != 0:
        sys.exit(f"{cmd} failed with status {status}")
    return out.decode(), seconds, usage.ru_maxrss / 1024


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--labels", type=int, default=800)
    parser.add_argument("--net-rounds", type=int, default=2, help="rounds of the net figures (0: none)")
    parser.add_argument("--out", default=os.path.join(ROOT, "docs", "SPEED.md"), help="the Markdown written ('' for none)")
    args = parser.parse_args()
    python = os.path.join(HERE, ".venv", "bin", "python")
    if not os.path.exists(python):
        sys.exit("no bench/pytorch/.venv: run bench/pytorch/setup.sh first")
    subprocess.run(["cargo", "build", "--quiet", "-p", "xtask"], cwd=ROOT, check=True)
    xtask = os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")), "debug", "xtask")
    with open(os.path.join(HERE, "lunar_lander_800.json")) as f:
        config = json.load(f)
    config["loop"]["iterations"] = args.labels
    config["loop"]["eval_every"] = max(1, args.labels // 2)
    work = tempfile.mkdtemp(prefix="qe-bench-pytorch-")
    config_path = os.path.join(work, "config.json")
    with open(config_path, "w") as f:
        json.dump(config, f)
    rows = {"qe-dagger": [], "PyTorch": []}
    try:
        for r in range(args.rounds):
            out_dir = os.path.join(work, f"run-{r}")
            _, seconds, mb = timed(
                [xtask, "run", "--config", config_path, "--seed", "0", "--out", out_dir], cwd=ROOT, stderr=subprocess.DEVNULL
            )
            with open(os.path.join(out_dir, "records.jsonl")) as f:
                records = [json.loads(line) for line in f]
            last = records[-1]
            steps = sum(r["train_steps"] for r in records) + sum(
                config["loop"]["eval_episodes"] * r["eval_mean_length"] for r in records if r["eval_mean_length"] is not None
            )
            evals = [round(r["eval_mean_return"], 1) for r in records if r["eval_mean_return"] is not None]
            rows["qe-dagger"].append((last["wall_seconds"], seconds, mb, last["total_queries"], int(steps), evals))
            out, seconds, mb = timed([python, os.path.join(HERE, "qe_dagger_lunar_lander.py"), "--json", "--labels", str(args.labels)])
            result = json.loads(out)
            evals = [round(e["mean_return"], 1) for e in result["evaluations"]]
            rows["PyTorch"].append((result["loop_s"], seconds, mb, result["labels"], result["env_steps"], evals))
    finally:
        shutil.rmtree(work)
    lines = [
        "| run | labels | loop s | process s | peak MB | env steps | loop µs per env step | evaluation returns |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, runs in rows.items():
        for loop_s, process_s, mb, labels, steps, evals in runs:
            per_step = 1e6 * loop_s / steps
            lines.append(
                f"| {name} | {labels} | {loop_s:.2f} | {process_s:.2f} | {mb:.1f} | {steps} | {per_step:.1f} | {evals} |"
            )
    med = {
        name: [statistics.median(r[i] for r in runs) for i in range(3)] + [statistics.median(r[0] / r[4] for r in runs)]
        for name, runs in rows.items()
    }
    ours, theirs = med["qe-dagger"], med["PyTorch"]
    lines += [
        "",
        f"PyTorch / qe-dagger, medians: loop {theirs[0] / ours[0]:.1f}x, process {theirs[1] / ours[1]:.1f}x, "
        f"peak memory {theirs[2] / ours[2]:.1f}x, loop time per env step {theirs[3] / ours[3]:.1f}x.",
        "",
        "The two learners learn differently, so their roll-outs differ in length: the per-step ratio says "
        "how much of the difference is speed rather than shorter episodes.",
    ]
    table = "\n".join(lines)
    if args.net_rounds > 0:
        table += "\n\n" + net_figures(python, args.net_rounds)
    print(table)
    if args.out:
        with open(os.path.join(HERE, "qe_dagger_lunar_lander.py")) as f:
            protocol = f.read().split('"""')[1].split("\n\n", 2)[2].split("\n\nIt prints")[0]
        machine = f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}, {platform.platform()}"
        with open(args.out, "w") as f:
            f.write(
                "# Speed: a QE-DAgger run against PyTorch + Gymnasium\n\n"
                "Written by `python3 bench/pytorch/run.py` (do not edit by hand), "
                f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {args.rounds} rounds of each, "
                f"alternating, on {machine}. qe-dagger: `cargo xtask run --config "
                "bench/pytorch/lunar_lander_800.json` (dev profile, as `cargo xtask` runs); PyTorch: "
                "`bench/pytorch/qe_dagger_lunar_lander.py`. Both on one thread. The protocol:\n\n"
                f"{protocol}\n\n{table}\n"
            )
        print(f"wrote {args.out}")


# The rows of the Rust bench's table that PyTorch's figures stand beside: (bench, net) of ours ->
# (bench, net) of `nets.py`. Our train step is timed two ways (a whole update of one step, which
# copies the weights in and out once, and a step within a longer update); PyTorch's has no copy.
PAIRS = [
    (("update of one step, batch 32", "lunar_8-16-16-16-4"), ("train step, batch 32", "LunarLander")),
    (("step within an update, batch 32", "lunar_8-16-16-16-4"), ("train step, batch 32", "LunarLander")),
    (("committee, 32 x T=32", "lunar_8-16-16-16-4"), ("committee, 32 x T=32", "LunarLander")),
    (("act (32 rows)", "lunar_8-16-16-16-4"), ("act, 32 passes", "LunarLander")),
    (("act at evaluation (1 row)", "lunar_8-16-16-16-4"), ("act at evaluation (1 row)", "LunarLander")),
    (("update of one step, batch 32", "fetch_28-256x3-4_concrete"), ("train step, batch 32", "Fetch, concrete")),
    (("step within an update, batch 32", "fetch_28-256x3-4_concrete"), ("train step, batch 32", "Fetch, concrete")),
    (("committee, 32 x T=32", "fetch_28-256x3-4_concrete"), ("committee, 32 x T=32", "Fetch, concrete")),
    (("act (32 rows)", "fetch_28-256x3-4_concrete"), ("act, 32 passes", "Fetch, concrete")),
    (("act at evaluation (1 row)", "fetch_28-256x3-4_concrete"), ("act at evaluation (1 row)", "Fetch, concrete")),
]


def seconds_of(text):
    """Seconds of a figure as the Rust table prints it ("14.0 µs", "8.77 ms")."""
    value, unit = text.split()
    return float(value) * {"µs": 1e-6, "ms": 1e-3, "s": 1.0}[unit]


def rust_table(bench):
    """{(bench, net): (ours, floor)} from one run of the Rust bench's table."""
    out = subprocess.run([bench, "--bench", "ratios"], cwd=os.path.join(ROOT, "crates", "il-nets"), check=True,
                         capture_output=True, text=True).stdout
    figures = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[4].endswith("x"):
            figures[(cells[0], cells[1])] = (seconds_of(cells[2]), seconds_of(cells[3]))
    missing = [ours for ours, _ in PAIRS if ours not in figures]
    if missing:
        sys.exit(f"the Rust bench's table has no row {missing[0]}: {out}")
    return figures


def net_figures(python, rounds):
    """The Markdown of the net figures, ours and PyTorch's, in alternating rounds."""
    built = subprocess.run(
        ["cargo", "bench", "-p", "il-nets", "--profile", "dev", "--bench", "nets", "--no-run", "--message-format=json"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout
    bench = [m["executable"] for m in map(json.loads, built.splitlines())
             if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "nets"][0]
    ours, theirs = [], []
    for _ in range(rounds):
        ours.append(rust_table(bench))
        out = subprocess.run([python, os.path.join(HERE, "nets.py"), "--json"], check=True, capture_output=True, text=True).stdout
        theirs.append({(f["bench"], f["net"]): f["seconds"] for f in json.loads(out)["figures"]})

    def shown(s):
        return f"{s * 1e3:.2f} ms" if s >= 1e-3 else f"{s * 1e6:.1f} µs"

    lines = [
        f"Net figures, medians over {rounds} alternating rounds of `cargo bench -p il-nets --profile dev --bench nets -- ratios` "
        "(each itself the median of 15 rounds, ours beside its floor: the same matrix products on faer) and "
        "`bench/pytorch/nets.py` (the same nets, minibatch, dropout and loss on PyTorch, one thread):",
        "",
        "| bench | net | qe-dagger | its floor | qe-dagger / floor | PyTorch | PyTorch / qe-dagger |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, their_key in PAIRS:
        o = statistics.median(t[key][0] for t in ours)
        f = statistics.median(t[key][1] for t in ours)
        p = statistics.median(t[their_key] for t in theirs)
        lines.append(f"| {key[0]} | {key[1]} | {shown(o)} | {shown(f)} | {o / f:.1f}x | {shown(p)} | {p / o:.1f}x |")
    plain = statistics.median(t[("committee, 32 x T=32", "Fetch, plain dropout 0.1")] for t in theirs)
    lines += [
        "",
        f"PyTorch's Fetch committee with plain Bernoulli dropout (rate 0.1) in place of concrete dropout's relaxed "
        f"masks: {shown(plain)}.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
