#!/usr/bin/env python3
"""Per-iteration candidates' mean of recorded searches, scored on more than one training seed.

A re-score is the same search replayed turn by turn (`--llm replay-turns:RUN/transcript`) with
another `--seed`: every reply the search trained is trained again, unchanged, on another training
seed and other held episodes. Its `summary.json` lies in `RUN/rescore/seed<N>/`. For each run this
prints, per iteration, the candidates' mean held fitness on the search's own seed, on each
re-score seed, and with each candidate's figure averaged over all of them, and says which steps of
that last mean rise, and the spread of one training: the standard deviation of the difference
between a candidate's figures on two seeds, over √2 (with the first re-score). A candidate is a
sample of an iteration: the attempt that trained (a reply the search refused and had repaired may
train as its first attempt in a re-score made with a later extraction; it is the same sample).

Usage: scripts/rescore-table.py DIR RUN [RUN ...]   (RUN: a folder of DIR, e.g. stride-t64-s0)"""
import json, math, os, sys


def per_sample(summary):
    """{iteration: {sample: held fitness}} of the trained candidates of `summary`."""
    out = {}
    for it in summary["iterations"]:
        row = out.setdefault(it["iteration"], {})
        for c in it["candidates"]:
            if c["status"] == "trained":
                row[c["sample"]] = c["fitness"]
    return out


def load(path):
    with open(path) as f:
        return json.load(f)


def main(argv):
    if len(argv) < 2:
        sys.exit(__doc__)
    root, runs = argv[0], argv[1:]
    rises_total = steps_total = 0
    diffs = []  # a candidate's figure on the search's seed minus on the first re-score's
    print("| run | iteration | seeds | search seed | " + "re-scores | " + "mean over seeds | rise |")
    print("|---|---|---|---|---|---|---|")
    for run in runs:
        d = os.path.join(root, run)
        search = per_sample(load(os.path.join(d, "summary.json")))
        rdir = os.path.join(d, "rescore")
        if not os.path.isdir(rdir):
            sys.exit(f"{rdir}: no re-scores of {run}")
        names = sorted(os.listdir(rdir))
        rescores = [per_sample(load(os.path.join(rdir, n, "summary.json"))) for n in names]
        prev = None
        for it in sorted(search):
            cands = sorted(set(search[it]).union(*(r.get(it, {}) for r in rescores)))
            # A candidate that trained in every scoring; one that failed in any is left out and named.
            both = [s for s in cands if s in search[it] and all(s in r.get(it, {}) for r in rescores)]
            if not both:
                print(f"| {run} | {it} | – | – | – | – | no candidate trained in every scoring |")
                continue
            seeds = [search[it]] + [r[it] for r in rescores]
            diffs += [search[it][s] - rescores[0][it][s] for s in both]
            means = [sum(f[s] for s in both) / len(both) for f in seeds]
            joint = sum(sum(f[s] for f in seeds) / len(seeds) for s in both) / len(both)
            left = [s for s in cands if s not in both]
            rise = "–" if prev is None else ("rises" if joint > prev else "falls")
            if prev is not None:
                steps_total += 1
                rises_total += joint > prev
            note = f" (sample {', '.join(map(str, left))} left out: not trained in every scoring)" if left else ""
            rs = " / ".join(f"{m:.3f}" for m in means[1:])
            print(f"| {run} | {it} | {len(seeds)} | {means[0]:.3f} | {rs} | {joint:.3f} | {rise}{note} |")
            prev = joint
    print(f"\nsteps where the mean over seeds rises: {rises_total} of {steps_total}")
    if len(diffs) > 1:
        m = sum(diffs) / len(diffs)
        sd = math.sqrt(sum((d - m) ** 2 for d in diffs) / (len(diffs) - 1))
        print(f"one training's spread: {sd / math.sqrt(2):.3f} m/s ({len(diffs)} candidates on two seeds)")


if __name__ == "__main__":
    main(sys.argv[1:])
