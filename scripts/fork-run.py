#!/usr/bin/env python3
"""Fork a finished or stopped `stride run` after its first N iterations, so that a change to the
prompts or the reflection can be measured on the very same replies and trainings up to there
(the README's real-LLM rows `stride-v5`, `stride-v3r`, `stride-t64r`, `stride-t64v4` and
`stride-t64v4r` were made with it; `stride-v4` with the same steps by hand, keeping the recorded reflection, which this script
rebuilds to the same text).

Usage: scripts/fork-run.py SRC_RUN DEST_RUN --keep N [--llm-url URL | --llm-openai URL] [--record DIR]
                           [--transcript DIR] [--prompts DIR] [--llm-dir DIR]

Copies SRC_RUN to DEST_RUN and removes from the copy everything of iterations N and later: their
candidate folders, replies, candidate records, reflections, training starts and executor handles,
the final stage (stored as the last iteration), and the summary, report and TensorBoard events
(a resume writes them again). The reflection
recorded after iteration N-1 is removed too, so the resumed run builds it with the binary that
resumes it. --llm-url and --record rewrite the LLM's base URL and the recording folder in the
copy's run.toml (a resume reads only that file); --llm-openai turns the copy of a run that was
not answered by a server (a replay of a recorded transcript, the offline proposer) into one
answered by the OpenAI-compatible server at URL (model `file`, no key, 2700 s a request, as the
README's real-LLM runs), so an iteration 0 rebuilt by a replay can be forked to a live answering
model (the `stride-t64k` rows); and --prompts sets its folder of prompt templates
(`stride run --prompts`), the change being measured; --llm-dir rewrites the folder a replay
answers from (a re-score of a forked run replays the fork's transcript on another seed, from the
re-score of its source; `scripts/rescore-table.py`); --transcript copies the recordings of the
kept iterations from DIR into the new recording folder, so the fork's transcript is whole.
Then: `stride run --resume DEST_RUN`.
"""
import argparse
import json
import os
import re
import shutil
import sqlite3
import sys

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("src")
ap.add_argument("dest")
ap.add_argument("--keep", type=int, required=True, help="iterations to keep (0 keeps none)")
ap.add_argument("--llm-url", help="new [config.llm] base_url")
ap.add_argument("--llm-openai", help="answer the copy from the OpenAI-compatible server at this URL")
ap.add_argument("--record", help="new [config.llm] record folder")
ap.add_argument("--transcript", help="recordings of SRC to copy for the kept iterations")
ap.add_argument("--prompts", help="new [config] prompts folder (template overrides)")
ap.add_argument("--llm-dir", help="new [config.llm] dir (the transcript a replay answers from)")
a = ap.parse_args()

if os.path.exists(a.dest):
    sys.exit(f"fork-run: {a.dest} exists; choose a new folder")
if not os.path.isfile(os.path.join(a.src, "run.toml")):
    sys.exit(f"fork-run: {a.src}/run.toml not found: not a run folder")
# The settings are edited in memory first, so a run.toml that cannot take them leaves no copy.
toml = os.path.join(a.src, "run.toml")
text = open(toml).read()
if a.llm_url and a.llm_openai:
    sys.exit("fork-run: --llm-url and --llm-openai both set the server; give one")
if a.llm_openai:
    head, sep, rest = text.partition("\n[config.llm]\n")
    if not sep:
        sys.exit(f"fork-run: {toml}: no [config.llm] table")
    body, sub, tail = rest.partition("\n[")
    # The backend's own keys go; the sampling settings and the price stay.
    kept = [l for l in body.splitlines() if l.split(" = ")[0] not in
            ("backend", "base_url", "model", "api_key_env", "dir", "replay_match", "timeout_s")]
    served = ['backend = "openai"', f"base_url = {json.dumps(a.llm_openai)}", 'model = "file"',
              'api_key_env = ""', "timeout_s = 2700.0"]
    if a.record and not any(l.startswith("record = ") for l in kept):
        kept.append('record = ""')  # filled in by --record below
    text = head + sep + "\n".join(served + kept) + "\n" + sub + tail
if a.llm_url:
    text, n = re.subn(r'(?m)^base_url = ".*"$', f"base_url = {json.dumps(a.llm_url)}", text)
    if n != 1:
        sys.exit(f"fork-run: {toml}: expected one base_url line, found {n}")
if a.record:
    text, n = re.subn(r'(?m)^record = ".*"$', f"record = {json.dumps(os.path.abspath(a.record))}", text)
    if n != 1:
        sys.exit(f"fork-run: {toml}: expected one record line (the source run recorded nothing?), found {n}")
if a.llm_dir:
    text, n = re.subn(r'(?m)^dir = ".*"$', f"dir = {json.dumps(os.path.abspath(a.llm_dir))}", text)
    if n != 1:
        sys.exit(f"fork-run: {toml}: expected one dir line (the source run is not a replay?), found {n}")
if a.prompts:
    line = f"prompts = {json.dumps(os.path.abspath(a.prompts))}"
    # Keys of [config] come before its first sub-table; replace the key there or add it.
    head, sep, rest = text.partition("\n[config]\n")
    if not sep:
        sys.exit(f"fork-run: {toml}: no [config] table")
    body, sub, tail = rest.partition("\n[")
    body, n = re.subn(r'(?m)^prompts = ".*"$', line, body)
    if n == 0:
        body = line + "\n" + body
    text = head + sep + body + sub + tail
shutil.copytree(a.src, a.dest, symlinks=True)
open(os.path.join(a.dest, "run.toml"), "w").write(text)
if a.record:
    os.makedirs(a.record, exist_ok=True)

for name in ["summary.json", "report.html"]:
    p = os.path.join(a.dest, name)
    if os.path.exists(p):
        os.remove(p)
shutil.rmtree(os.path.join(a.dest, "tb"), ignore_errors=True)

db = sqlite3.connect(os.path.join(a.dest, "stride.db"))
terrains = [r[0] for r in db.execute("select distinct terrain from candidates")]
dropped = [r[0] for r in db.execute("select id from candidates where iteration >= ?", (a.keep,))]
with db:
    db.execute("delete from replies where iteration >= ?", (a.keep,))
    db.execute("delete from candidates where iteration >= ?", (a.keep,))
    # The reflection of iteration k is what iteration k + 1 is asked with.
    db.execute("delete from feedback where iteration >= ?", (a.keep - 1,))
    for cid in dropped:
        db.execute("delete from training_starts where id = ?", (cid,))
        db.execute("delete from meta where key = ?", (f"job:{cid}",))
db.close()
for t in terrains:
    tdir = os.path.join(a.dest, t)
    for d in os.listdir(tdir):
        m = re.fullmatch(r"i(\d+)", d)
        if m and int(m.group(1)) >= a.keep:
            shutil.rmtree(os.path.join(tdir, d))
        elif d == "final":
            shutil.rmtree(os.path.join(tdir, d))


if a.transcript:
    if not a.record:
        sys.exit("fork-run: --transcript needs --record")
    for f in os.listdir(a.transcript):
        r = json.load(open(os.path.join(a.transcript, f)))
        if r["turn"]["iteration"] < a.keep:
            shutil.copy(os.path.join(a.transcript, f), a.record)
print(f"forked {a.src} -> {a.dest}: kept iterations 0..{a.keep - 1}, dropped {len(dropped)} candidates")
