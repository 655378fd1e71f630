"""Times qe-dagger and the PyTorch + Gymnasium reference on the same protocol, back to back.

    python3 bench/pytorch/run.py [--rounds 2] [--labels 800]

Runs, alternately and `--rounds` times each, `cargo xtask run --config
bench/pytorch/lunar_lander_800.json` (the dev profile, as `cargo xtask` runs) and
`bench/pytorch/qe_dagger_lunar_lander.py` in `bench/pytorch/.venv` (made by `setup.sh`), and
prints, for each: the loop's seconds (qe-dagger: the last record's `wall_seconds`; PyTorch:
everything after imports and env creation), the whole process's seconds and its peak memory,
then the ratios of the medians, and writes them to `docs/SPEED.md` (`--out`). Standard library
only.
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


if __name__ == "__main__":
    main()
