#!/usr/bin/env bash
# On a machine with a hardware GPU: build, run the GPU parity tests on the real Vulkan adapter,
# and time one prediction at the Qwen3.5-0.8B shapes (T = 1024, 64 queries) on the GPU and on the
# CPU, plus PyTorch (fp32) on the same card for the same backbone forward. Results land in
# $OUT (default target/gpu_check) as JSON and a log; copy the table into the README.
#   scripts/gpu_check.sh            (PYTHON=... for an interpreter with torch + CUDA)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-target/gpu_check}
mkdir -p "$out"
cargo build --release
./target/release/glam devices | tee "$out/devices.md"
# The tests open the best adapter (hardware before software) and print their errors.
cargo test --release --test gpu_ops --test gpu_resources --test backbone_parity --test glam_parity -- --nocapture 2>&1 | tee "$out/tests.log" | grep -E "test result|gpu\)|rel err" || true
grep -q "FAILED" "$out/tests.log" && { echo "GPU tests failed, see $out/tests.log"; exit 1; }
cfg=models/qwen3_5-0.8b/config.json
./target/release/glam bench --config "$cfg" --random-weights --tokens 1024 --queries 64 --runs 10 --backend gpu --json "$out/glam_gpu.json" | tee "$out/bench.md"
./target/release/glam bench --config "$cfg" --random-weights --tokens 1024 --queries 64 --runs 3 --warmup 1 --backend cpu --json "$out/glam_cpu.json" | tail -1 | tee -a "$out/bench.md"
if "${PYTHON:-python3}" -c "import torch, transformers; assert torch.cuda.is_available()" 2>/dev/null; then
  "${PYTHON:-python3}" scripts/bench_transformers.py --config "$cfg" --seq 1024 --runs 10 --device cuda --json "$out/torch_cuda.json"
else
  echo "no torch with CUDA here: the PyTorch figure is missing" | tee "$out/torch_cuda.json"
fi
