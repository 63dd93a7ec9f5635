#!/usr/bin/env python3
"""Per-iteration table of recorded searches (bench/real-llm/<method>-s<seed>/summary.json and its
transcript/), as the README shows it: for each method and iteration, per seed, the best and mean
held fitness of the iteration's trained candidates, the held success and falls of its best, the best
so far, first-attempt and final code success, and the tokens asked and answered.

Usage: scripts/real-llm-table.py [--means] DIR [GROUP ...]   (GROUP: a run-name prefix, e.g. stride eureka)
--means prints, instead, each group's best so far and candidate mean per iteration averaged over its seeds."""
import json, os, sys
from collections import defaultdict

args = sys.argv[1:]
means = "--means" in args
args = [a for a in args if a != "--means"]
root = args[0]
runs = [d for d in os.listdir(root) if os.path.isdir(os.path.join(root, d))]
groups = args[1:] or sorted({d.rsplit("-s", 1)[0] for d in runs})


def members(group):
    """The run folders of `group`, one per seed."""
    return sorted(d for d in runs if d.rsplit("-s", 1)[0] == group)


def load(name):
    d = os.path.join(root, name)
    s = json.load(open(os.path.join(d, "summary.json")))
    tokens = defaultdict(lambda: [0, 0])
    tdir = os.path.join(d, "transcript")
    if os.path.isdir(tdir):
        for f in os.listdir(tdir):
            r = json.load(open(os.path.join(tdir, f)))
            it = r["turn"]["iteration"]
            tokens[it][0] += r["reply"]["usage"]["input_tokens"]
            tokens[it][1] += r["reply"]["usage"]["output_tokens"]
    return s, tokens


def rows(s, tokens):
    out = []
    best = None
    for it in s["iterations"]:
        cands = it["candidates"]
        k = s["budget"]["samples"]
        trained = [c for c in cands if c["status"] == "trained"]
        first = sum(1 for c in trained if c["attempt"] == 0)
        fit = [c["fitness"] for c in trained]
        top = max(trained, key=lambda c: c["fitness"]) if trained else None
        if top and (best is None or top["fitness"] > best):
            best = top["fitness"]
        out.append({
            "best": top["fitness"] if top else None,
            "mean": sum(fit) / len(fit) if fit else None,
            "succ": top["success_rate"] if top else None,
            "falls": top["fall_rate"] if top else None,
            "so_far": best,
            "code": f"{first}/{k} → {len(trained)}/{k}",
            "tok": tokens.get(it["iteration"], [0, 0]),
        })
    return out


def f(v, p=3):
    return "–" if v is None else f"{v:.{p}f}"


if means:
    print("| method | iteration | seeds | best so far, mean over seeds m/s | candidates' mean, mean over seeds m/s |")
    print("|---|---|---|---|---|")
    for g in groups:
        names = members(g)
        per = [rows(*load(n)) for n in names]
        for i in range(max(len(r) for r in per)):
            at = [r[i] for r in per if i < len(r) and r[i]["so_far"] is not None]
            so_far = sum(r["so_far"] for r in at) / len(at)
            trained = [r["mean"] for r in at if r["mean"] is not None]
            mean = f(sum(trained) / len(trained)) if trained else "–"
            print(f"| {g} | {i} | {len(at)} | {so_far:.3f} | {mean} |")
    sys.exit(0)

print("| method | iteration | seed | best held fitness m/s | mean held fitness m/s | held success (falls) of the best | best so far | code success first → final | tokens in / out |")
print("|---|---|---|---|---|---|---|---|---|")
for g in groups:
    names = members(g)
    per = {n: rows(*load(n)) for n in names}
    iters = max(len(r) for r in per.values())
    for i in range(iters):
        for n in names:
            r = per[n][i] if i < len(per[n]) else None
            if r is None:
                continue
            seed = n.rsplit("-s", 1)[1]
            print(f"| {g} | {i} | {seed} | {f(r['best'])} | {f(r['mean'])} | {f(r['succ'] * 100 if r['succ'] is not None else None, 0)} % ({f(r['falls'] * 100 if r['falls'] is not None else None, 0)} %) | {f(r['so_far'])} | {r['code']} | {r['tok'][0] / 1000:.1f} k / {r['tok'][1] / 1000:.1f} k |")
