#!/usr/bin/env python3
"""Train the candidates of a finished search again under other PPO settings, and print each one's
held evaluation: the README's rollout and minibatch sweep.

Each training is the candidate's own job file (`RUN/flat/<candidate>/job.json`: its reward, budget,
held-episode seed) with only the fields a variant names changed, run with `stride worker job
--spec`, so its held figures are the ones the search would have scored. Steps, not wall time, end
every training: the figures do not depend on the machine or on how many run side by side.

Usage: scripts/ppo-sweep.py STRIDE RUN VARIANTS OUT CANDIDATES SEEDS [JOBS]
  STRIDE      the stride binary
  RUN         a finished run's directory (its flat/<candidate>/job.json files are read)
  VARIANTS    a JSON file: {"name": {"train.ppo.num_envs": 64, ...}, ...}; {} is the job as it was
  OUT         where the trainings go (OUT/<variant>/<candidate>/seed<N>/); finished ones are reused
  CANDIDATES  comma-separated, e.g. i2/s0a0,i1/s3a0,sparse,human
  SEEDS       comma-separated training seeds, e.g. 0,1
  JOBS        trainings side by side (default 2), each on the job's own thread count"""
import json, os, subprocess, sys
from concurrent.futures import ThreadPoolExecutor

if len(sys.argv) not in (7, 8):
    sys.exit(__doc__)
stride, run, variants_file, out, cands, seeds = sys.argv[1:7]
jobs = int(sys.argv[7]) if len(sys.argv) == 8 else 2
variants = json.load(open(variants_file))
cands = cands.split(",")
seeds = [int(s) for s in seeds.split(",")]


def train(name, overrides, cand, seed):
    job = json.load(open(os.path.join(run, "flat", cand, "job.json")))
    for dotted, value in overrides.items():
        *path, last = dotted.split(".")
        node = job
        for key in path:
            node = node[key]
        if last not in node:
            sys.exit(f"{variants_file}: variant {name}: {dotted} is not a field of the job")
        node[last] = value
    job["train"]["seed"] = seed
    # The wall-time guard would make a loaded machine's result differ; steps end these trainings.
    job["train"]["max_minutes"] = 600.0
    d = os.path.join(out, name, cand.replace("/", "_"), f"seed{seed}")
    outcome = os.path.join(d, "outcome.json")
    if not os.path.exists(outcome):
        os.makedirs(d, exist_ok=True)
        job["dir"] = d
        with open(os.path.join(d, "job.json"), "w") as f:
            json.dump(job, f)
        with open(os.path.join(d, "log"), "w") as log:
            subprocess.run([stride, "worker", "job", "--spec", os.path.join(d, "job.json")],
                           stdout=log, stderr=subprocess.STDOUT, check=False)
    try:
        o = json.load(open(outcome))
        e = o["evaluation"]
        row = (name, cand, seed, e["mean_speed"], e["success_rate"], e["fall_rate"])
    except (OSError, KeyError, ValueError) as err:
        print(f"{name} {cand} seed {seed}: no outcome ({err}); see {d}/log", file=sys.stderr)
        return None
    print(f"{name:16s} {cand:8s} seed {seed}: {row[3]:.3f} m/s, success {row[4]:.0%}, falls {row[5]:.0%}",
          flush=True)
    return row


tasks = [(n, o, c, s) for n, o in variants.items() for c in cands for s in seeds]
with ThreadPoolExecutor(jobs) as pool:
    rows = [r for r in pool.map(lambda t: train(*t), tasks) if r]
print("\nvariant          | mean speed m/s | mean success | mean falls | each (m/s)")
for name in variants:
    rs = [r for r in rows if r[0] == name]
    if rs:
        mean = lambda i: sum(r[i] for r in rs) / len(rs)
        each = " ".join(f"{r[3]:.2f}" for r in rs)
        print(f"{name:16s} | {mean(3):.3f} | {mean(4):.0%} | {mean(5):.0%} | {each}")
