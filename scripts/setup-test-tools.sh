#!/usr/bin/env bash
# Installs what the tests use besides Rust and MuJoCo: Debian's ffmpeg (video encoding and ffprobe),
# Chromium (the report test), Mesa's EGL and GLX with its software rasteriser (headless rendering;
# Xvfb for the viewer test), and a Python virtual environment in vendor/py with onnxruntime (the ONNX
# export test) and tensorboard + tbparse (the TensorBoard test). Idempotent: installs only what is missing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

debs=(ffmpeg chromium libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libglx-mesa0 xvfb xauth)
missing=()
for p in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

py="$root/vendor/py"
stamp="$py/.installed-1"
if [ ! -f "$stamp" ]; then
  rm -rf "$py"
  python3 -m venv "$py"
  "$py/bin/pip" install --quiet --disable-pip-version-check \
    "numpy>=1.26,<3" "onnxruntime>=1.17,<2" "onnx>=1.15,<2" "tensorboard>=2.15,<3" "tbparse==0.0.9"
  touch "$stamp"
fi

# A real single-host Slurm for the executor's test (slurm-wlm and munge from Debian).
"$root/scripts/setup-slurm.sh"
