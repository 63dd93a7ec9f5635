#!/usr/bin/env python3
"""Each revision of recorded searches against the reward it revised, read on re-score seeds.

The parent of a revision is the best so far of the iteration before, chosen on the search's own
training seed, so its figure there is the luckiest of its iteration and every revision looks
worse than it beside it. A re-score (`scripts/rescore-table.py`: the search replayed turn by turn
with another `--seed`) trains the parent and its revisions again on a seed that chose nothing, so
the difference there says whether a revision improved on its parent. For each revision this prints
that difference on each re-score seed and its mean, and the reward terms (`t.add("name", …)`) the
revision removed from its parent and added. The summary lines give the mean difference and the
number of revisions better than their parent, over all of them and split by whether the revision
removed a term that pays for using the legs (a name containing one of LEG_WORDS; a reading aid,
since names are the model's own).

Usage: scripts/revision-table.py DIR RUN [RUN ...]   (RUN: a folder of DIR with rescore/seed<N>/)"""
import json
import os
import re
import sys

LEG_WORDS = ("step", "stride", "cadence", "place", "land", "touch", "air", "flight", "altern",
             "gait", "swing")


def load(path):
    with open(path) as f:
        return json.load(f)


def by_sample(summary):
    """{(iteration, sample): held fitness} of the trained candidates of `summary`."""
    return {(it["iteration"], c["sample"]): c["fitness"]
            for it in summary["iterations"] for c in it["candidates"] if c["status"] == "trained"}


def code_of(reply):
    """The last fenced block of a reply, or the reply's tail after an unclosed fence."""
    blocks = re.findall(r"```[a-z]*\n(.*?)(?:```|\Z)", reply, re.S)
    return blocks[-1] if blocks else ""


def terms(code):
    return set(re.findall(r'\.add\(\s*"([^"]+)"', code))


def replies(transcript):
    """{(iteration, sample, attempt): reply text} of a recorded transcript."""
    out = {}
    for name in os.listdir(transcript):
        r = load(os.path.join(transcript, name))
        t = r["turn"]
        out[(t["iteration"], t["sample"], t["attempt"])] = r["reply"]["text"]
    return out


def mean(xs):
    return sum(xs) / len(xs)


def main(argv):
    if len(argv) < 2:
        sys.exit(__doc__)
    root, runs = argv[0], argv[1:]
    rows = []
    print("| run | revision | of | re-score difference m/s | mean | removed terms | added terms |")
    print("|---|---|---|---|---|---|---|")
    for run in runs:
        d = os.path.join(root, run)
        search = load(os.path.join(d, "summary.json"))
        rdir = os.path.join(d, "rescore")
        if not os.path.isdir(rdir):
            sys.exit(f"{rdir}: no re-scores of {run}")
        rescores = [by_sample(load(os.path.join(rdir, n, "summary.json"))) for n in sorted(os.listdir(rdir))]
        said = replies(os.path.join(d, "transcript"))
        # candidate id -> (iteration, sample, attempt), of the candidates that trained
        turn = {c["id"]: (it["iteration"], c["sample"], c["attempt"])
                for it in search["iterations"] for c in it["candidates"] if c["status"] == "trained"}
        best = {it["iteration"]: it["best_so_far"]["id"] for it in search["iterations"]}
        for it in search["iterations"]:
            i = it["iteration"]
            if i == 0:
                continue
            parent = best[i - 1]
            pkey = turn[parent][:2]
            pterms = terms(code_of(said[turn[parent]]))
            for c in it["candidates"]:
                key = (i, c["sample"])
                if c["status"] != "trained" or not all(key in r and pkey in r for r in rescores):
                    continue
                diffs = [r[key] - r[pkey] for r in rescores]
                mine = terms(code_of(said[key + (c["attempt"],)]))
                removed, added = sorted(pterms - mine), sorted(mine - pterms)
                legs = any(w in n.lower() for n in removed for w in LEG_WORDS)
                rows.append((mean(diffs), legs))
                ds = " / ".join(f"{x:+.3f}" for x in diffs)
                print(f"| {run} | {c['id']} | {parent} | {ds} | {mean(diffs):+.3f} | "
                      f"{', '.join(removed) or '–'} | {', '.join(added) or '–'} |")
    print()
    for name, group in [("all revisions", rows),
                        ("removed a leg term", [r for r in rows if r[1]]),
                        ("kept every leg term", [r for r in rows if not r[1]])]:
        if group:
            better = sum(1 for r in group if r[0] > 0)
            print(f"{name}: {len(group)}, mean difference {mean([r[0] for r in group]):+.3f} m/s, "
                  f"{better} better than their parent")


if __name__ == "__main__":
    main(sys.argv[1:])
