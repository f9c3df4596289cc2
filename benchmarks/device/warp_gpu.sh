#!/usr/bin/env bash
# On the GPU machine, from the repo root (see README.md here):
#   bash benchmarks/device/warp_gpu.sh load .dev/callK    stash one load of wheels (calls 1 and 2)
#   bash benchmarks/device/warp_gpu.sh run .dev/call3     stash the last, install, measure into $OUT
set -euo pipefail
STASH=/tmp/unibyd_wheels
mkdir -p "$STASH"
cp "$2"/* "$STASH"/
ls -la "$STASH"
[ "$1" = "load" ] && exit 0
cd "$STASH"
cat warp.part.* > "$(cut -d' ' -f3 warp.sha256)"
sha256sum -c warp.sha256
rm warp.part.*
cd - > /dev/null
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "$STASH"/*.whl
export PYTHONPATH=/tmp/site:$PWD/src PYTHONUNBUFFERED=1 UNIBYD_SHARED=/nonexistent MUJOCO_GL=egl
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$OUT/gpu.txt"
python3 -c "import warp as wp; wp.init(); print(wp.get_preferred_device())" | tee -a "$OUT/gpu.txt"
# throughput (5-finger built-in hand, synthetic lift: nothing from ../shared travels), then the parity
# tests, which run on Warp's preferred device, the GPU here (the GRAB one skips without ../shared)
timeout 270 python3 benchmarks/sim_throughput.py --sim warp --hand five_finger_dexterous --envs 1024 4096 8192 \
  --steps 50 2>&1 | tee "$OUT/warp_throughput.txt" || true
timeout 150 python3 -m pytest -q -s -W always tests/sim/test_warp.py 2>&1 | tail -25 | tee "$OUT/parity.txt" || true
# torchrun with CUDA present: gloo, each process on GPU LOCAL_RANK modulo the GPUs (two share this one)
timeout 90 python3 -m pytest -q tests/rl/test_distributed.py 2>&1 | tail -5 | tee "$OUT/distributed.txt" || true
