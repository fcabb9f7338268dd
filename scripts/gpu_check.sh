#!/usr/bin/env bash
# The hardware check, run on the GPU machine from the bundle scripts/gpu_bundle.sh makes (no Rust
# toolchain, no network): the adapters, the GPU parity tests on the real adapter, `glam bench`
# at the Qwen3.5-0.8B shapes (T = 1024 and 4096, 64 queries) with its per-op profile, the GEMM
# kernels alone, and `transformers` and PyTorch's matmul on the same card in the same run.
# Results: a folder of JSON and logs plus summary.md, the README's GPU table.
#
#   BUNDLE/gpu_check.sh [RESULTS]     (default ./gpu-check; PYTHON=... for torch with CUDA)
#
# Each step has its own time limit and all share one budget (BUDGET seconds, default 540), so the
# whole check stays under 10 minutes; the figures that matter most run first. A failed step is
# recorded and the others still run. The exit status is that of the parity tests.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=$(mkdir -p "${1:-gpu-check}" && cd "${1:-gpu-check}" && pwd)
py=${PYTHON:-python3}
exec > >(tee "$out/check.log") 2>&1
cd "$here"
cfg=models/qwen3_5-0.8b/config.json
echo "bundle: $(tr '\n' ';' < MANIFEST)"

# The loader: the system's where it has one, else the bundle's.
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1 '; then
  export LD_LIBRARY_PATH="$here/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  echo "vulkan loader: the bundle's"
fi
# NVIDIA's Vulkan driver is its libGLX_nvidia; a container that mounts it without the ICD
# manifest gets one written here.
if ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1 &&
  ldconfig -p 2>/dev/null | grep -q libGLX_nvidia.so.0; then
  printf '{"file_format_version": "1.0.1", "ICD": {"library_path": "libGLX_nvidia.so.0", "api_version": "1.3"}}\n' \
    > "$out/nvidia_icd.json"
  export VK_DRIVER_FILES="$out/nvidia_icd.json" VK_ICD_FILENAMES="$out/nvidia_icd.json"
  echo "vulkan driver: NVIDIA's, through $out/nvidia_icd.json"
fi
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$out/nvidia-smi.csv" 2>&1 || true
cat "$out/nvidia-smi.csv"

deadline=$((SECONDS + ${BUDGET:-540}))
step() { # NAME SECONDS COMMAND...: runs it within its limit and the budget; records its status.
  local name=$1 limit=$2
  shift 2
  local left=$((deadline - SECONDS))
  [ "$left" -lt "$limit" ] && limit=$left
  echo "== $name (limit ${limit} s)"
  local start=$SECONDS rc=124
  if [ "$limit" -ge 5 ]; then
    timeout "$limit" "$@" > "$out/$name.log" 2>&1
    rc=$?
  else
    echo "skipped: the time budget is spent" > "$out/$name.log"
  fi
  echo "{\"step\": \"$name\", \"rc\": $rc, \"seconds\": $((SECONDS - start))}" >> "$out/steps.jsonl"
  tail -n 15 "$out/$name.log"
  return $rc
}
bench() { # T
  step "glam-bench-T$1" 60 bin/glam --profile bench --config "$cfg" --random-weights --tokens "$1" \
    --queries 64 --runs 10 --backend gpu --json "$out/glam-bench-T$1.json"
}
torch() { # T DTYPE
  step "torch-T$1-$2" 45 "$py" scripts/bench_transformers.py --config "$cfg" --seq "$1" --runs 10 \
    --device cuda --dtype "$2" --json "$out/torch-T$1-$2.json"
}
has_torch=0
"$py" -c "import torch, transformers; assert torch.cuda.is_available()" 2>/dev/null && has_torch=1
[ $has_torch = 1 ] || echo "no torch with CUDA for $py: the PyTorch figures are missing" | tee "$out/torch-missing.txt"

rm -f "$out/steps.jsonl"
step devices 30 bin/glam devices
grep -qE '\| (DiscreteGpu|IntegratedGpu|VirtualGpu) \|' "$out/devices.log" ||
  echo "no hardware adapter: every GPU figure below is of a software one"
export GLAM_ROOT=$here GLAM_REQUIRE_GPU=1
tests_rc=0
step test-gpu_ops 60 bin/gpu_ops --nocapture || tests_rc=1
bench 1024
step glam-gemm 45 bin/glam bench --gemm --config "$cfg" --random-weights --tokens 1024 --runs 10 \
  --json "$out/glam-gemm.json"
if [ $has_torch = 1 ]; then
  torch 1024 float32
  torch 1024 bfloat16
  step torch-gemm 45 "$py" scripts/gemm_ceiling.py --config "$cfg" --tokens 1024 --device cuda \
    --json "$out/torch-gemm.json"
fi
step test-gpu_resources 45 bin/gpu_resources --nocapture || tests_rc=1
step test-backbone_parity 75 bin/backbone_parity --nocapture || tests_rc=1
step test-glam_parity 120 bin/glam_parity --nocapture || tests_rc=1
bench 4096
if [ $has_torch = 1 ]; then
  torch 4096 float32
  torch 4096 bfloat16
fi
# The encoder's feature step (four 224 x 224 views), with its GPU op profile, and transformers'.
enc=models/siglip2-base-patch16-224/config.json
step glam-encoder 60 bin/glam --profile bench --encoder "$enc" --random-weights --runs 10 \
  --backend gpu --json "$out/glam-encoder.json"
if [ $has_torch = 1 ]; then
  step torch-encoder 60 "$py" scripts/bench_transformers.py --config "$enc" --images 4 --runs 10 \
    --device cuda --json "$out/torch-encoder.json"
fi
"$py" scripts/gpu_summary.py "$out" > "$out/summary.md" 2>&1 || echo "summary failed: see $out/summary.md"
cat "$out/summary.md"
exit $tests_rc
