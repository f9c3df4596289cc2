#!/usr/bin/env bash
# Here (no GPU needed): fetch the wheels the GPU machine lacks and split them into loads that fit one
# device call (64 MiB with the working tree). Writes .dev/call1 .. .dev/call3 (ignored by git via
# .git/info/exclude). Then run the three device calls of benchmarks/device/README.md.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
grep -qx "/.dev/" .git/info/exclude 2>/dev/null || echo "/.dev/" >> .git/info/exclude
rm -rf .dev && mkdir -p .dev/all .dev/call1 .dev/call2 .dev/call3
py() { python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .dev/all "$@"; }
# the device image has torch, numpy, scipy, matplotlib, imageio, tqdm, absl-py, etils, cloudpickle
py mujoco==4.2.0 mujoco-core==4.2.0 mujoco-studio==4.2.0 mujoco-warp==4.2.0 warp-lang==1.20.1 glfw pyopengl \
  tyro==1.0.17 docstring_parser==0.18.0 typeguard==4.7.0 shtab gymnasium farama-notifications mujoco-menagerie
warp=$(ls .dev/all/warp_lang-*.whl)
(cd .dev/all && sha256sum "$(basename "$warp")" > warp.sha256)
split -n 3 -d "$warp" .dev/all/warp.part.
rm "$warp"
for k in 0 1 2; do mv ".dev/all/warp.part.0$k" ".dev/call$((k + 1))/"; done
mv .dev/all/warp.sha256 .dev/call3/
# the small wheels (~25 MB) into whichever load is lightest, biggest first
for f in $(ls -S .dev/all/*.whl); do
  lightest=$(du -sb .dev/call1 .dev/call2 .dev/call3 | sort -n | head -1 | cut -f2)
  mv "$f" "$lightest/"
done
rmdir .dev/all
du -sh .dev/call*
for d in .dev/call*; do
  [ "$(du -sm "$d" | cut -f1)" -le 62 ] || { echo "error: $d is over the 64 MiB a device call carries" >&2; exit 1; }
done
