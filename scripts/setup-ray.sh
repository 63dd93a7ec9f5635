#!/usr/bin/env bash
# Opt-in (CI does not run it): a real local Ray head for the integration tests that submit jobs to
# Ray's Jobs REST API at http://127.0.0.1:8265.
#   scripts/setup-ray.sh [start]   install Ray into vendor/ray (a venv) if missing, start the head if the
#                                  API does not answer yet, wait (bounded) for it, print one line
#   scripts/setup-ray.sh stop      stop the head (`ray stop`: every Ray process of this machine)
#   scripts/setup-ray.sh status    print one line; exit 1 when the API does not answer
# The head runs in the host network namespace with every address on loopback (GCS 127.0.0.1:6380,
# dashboard/Jobs API 127.0.0.1:8265): Ray maps --node-ip-address=127.0.0.1 to eth0's address unless
# RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 (which on Linux only turns off that mapping and adding other
# nodes). No token auth (RAY_AUTH_MODE=disabled; recent Ray refuses to start without a token otherwise).
# Job entrypoints run as this user on this host's file system, in the repository root, with the
# environment of this script (not of the submitter; pass extra variables via runtime_env.env_vars).
# Logs: /tmp/ray/session_latest/logs/, vendor/ray/head.log.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/vendor/ray"
ray_version="2.61.0"
api="http://127.0.0.1:8265"
export RAY_USAGE_STATS_ENABLED=0 RAY_AUTH_MODE=disabled RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0

answers() { curl -s -m 2 -o /dev/null -f "$api/api/version"; }
version() { curl -s -m 2 "$api/api/version" | sed -n 's/.*"ray_version": *"\([^"]*\)".*/\1/p'; }

case "${1:-start}" in
  stop)
    if [ -x "$venv/bin/ray" ]; then "$venv/bin/ray" stop >/dev/null 2>&1 || "$venv/bin/ray" stop --force >/dev/null 2>&1 || true; fi
    if answers; then echo "ray: head at $api still answers" >&2; exit 1; fi
    echo "ray: stopped"
    exit 0 ;;
  status)
    if answers; then echo "ray: head up at $api (ray $(version))"; exit 0; fi
    echo "ray: no head at $api"; exit 1 ;;
  start) ;;
  *) echo "usage: $0 [start|stop|status]" >&2; exit 2 ;;
esac

t0=$(date +%s.%N)
stamp="$venv/.installed-$ray_version"
if [ ! -f "$stamp" ]; then
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "ray[default]==$ray_version"
  touch "$stamp"
fi

if answers; then
  echo "ray: head already up at $api (ray $(version))"
  exit 0
fi
# A head that no longer answers (or one left from another session) would make `ray start` refuse.
if pgrep -x gcs_server >/dev/null || pgrep -x raylet >/dev/null; then
  "$venv/bin/ray" stop --force >/dev/null 2>&1 || true
fi
(
  cd "$root"
  "$venv/bin/ray" start --head --node-ip-address=127.0.0.1 --port=6380 \
    --dashboard-host=127.0.0.1 --dashboard-port=8265 --num-cpus="$(nproc)" --disable-usage-stats
) >"$venv/head.log" 2>&1 || { tail -n 20 "$venv/head.log" >&2; exit 1; }

for _ in $(seq 300); do answers && break; sleep 0.2; done # 60 s
secs=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
if answers; then
  echo "ray: head up at $api (ray $(version), $(nproc) CPUs) in ${secs}s"
else
  echo "ray: head started but $api does not answer after ${secs}s; see $venv/head.log" >&2
  exit 1
fi
