#!/usr/bin/env bash
# Fetches the MuJoCo shared library that `mujoco-rs` links against into vendor/mujoco/lib.
#
# MuJoCo is not on crates.io or Debian (Debian has 2.2.2 only), and GitHub is out of reach here; the PyPI
# wheel of the exact version mujoco-rs 7.0 pins (3.17.0) ships libmujoco.so and the headers, so we take it
# from there with pip, the registry's normal client. Idempotent: does nothing when the library is present.
set -euo pipefail
MUJOCO_VERSION=3.17.0
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$root/vendor/mujoco"
lib="$dest/lib/libmujoco.so.$MUJOCO_VERSION"
if [ -f "$lib" ]; then
  exit 0
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python3 -m pip download --quiet --no-deps --only-binary=:all: \
  --python-version 3.11 --platform manylinux_2_28_x86_64 \
  "mujoco==$MUJOCO_VERSION" -d "$tmp"
wheel="$(ls "$tmp"/mujoco-"$MUJOCO_VERSION"-*.whl)"
python3 - "$wheel" "$tmp/x" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    for n in z.namelist():
        if n.startswith("mujoco/libmujoco") or n.startswith("mujoco/include/"):
            z.extract(n, sys.argv[2])
PY
mkdir -p "$dest/lib"
cp "$tmp/x/mujoco/libmujoco.so.$MUJOCO_VERSION" "$dest/lib/"
ln -sf "libmujoco.so.$MUJOCO_VERSION" "$dest/lib/libmujoco.so"
rm -rf "$dest/include" && cp -r "$tmp/x/mujoco/include" "$dest/include"
echo "MuJoCo $MUJOCO_VERSION installed in $dest"
