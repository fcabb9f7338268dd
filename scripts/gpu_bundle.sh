#!/usr/bin/env bash
# Everything the hardware check needs on a GPU machine that has the NVIDIA driver and Python but
# no Rust toolchain and no network: the stripped `glam` binary and GPU test binaries, the Vulkan
# loader (a bare machine may lack it), the models and fixtures the tests read, the PyTorch
# scripts, and scripts/gpu_check.sh, which runs it all there. At most 64 MiB, or it fails.
#
#   scripts/gpu_bundle.sh [OUT]          (default target/gpu-bundle)
#   then, on the GPU machine:  OUT/gpu_check.sh [RESULTS]     (PYTHON=... for torch with CUDA)
#
# Needs the Vulkan loader installed here (Debian's libvulkan1), as CI has it.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/gpu-bundle}
limit=$((64 << 20))
tests=(gpu_ops gpu_resources backbone_parity glam_parity)

rm -rf "$out"
mkdir -p "$out/bin" "$out/lib" "$out/scripts" "$out/tests"
# The executables cargo built, from its JSON messages (the test binaries' names carry a hash).
built() {
  python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable"):
        print(m["target"]["name"], m["executable"])'
}
cargo build --release --bin glam --message-format=json | built | while read -r name exe; do
  cp "$exe" "$out/bin/$name"
done
# The release profile: a third smaller than the test profile's, once stripped.
cargo test --release --no-run "${tests[@]/#/--test=}" --message-format=json | built | while read -r name exe; do
  if [[ " ${tests[*]} " == *" $name "* ]]; then cp "$exe" "$out/bin/$name"; fi
done
for t in glam "${tests[@]}"; do
  [ -x "$out/bin/$t" ] || { echo "gpu_bundle: $t was not built" >&2; exit 1; }
  strip "$out/bin/$t"
done
# The Vulkan loader; the GPU's own driver (NVIDIA's libGLX_nvidia) comes with the machine.
loader=$(dpkg -L libvulkan1 2>/dev/null | grep -E '/libvulkan\.so\.1\.[0-9.]+$' | head -1 || true)
[ -n "$loader" ] || { echo "gpu_bundle: install Debian's libvulkan1 (the Vulkan loader) first" >&2; exit 1; }
cp "$loader" "$out/lib/libvulkan.so.1"
# What the test binaries read, found through GLAM_ROOT (tests/common/mod.rs).
cp -r tests/fixtures "$out/tests/"
# The trained models (glam_parity checks every one present) and the configs the benchmarks
# build (the backbones', the encoder's), without their training records. Not glam-hard-256 (19 MB) nor glam-hard: the limit
# cannot hold them, glam-hard has glam-tiny's config.json (the same kernels at the same shapes)
# and glam-hard-256 the same kernels at other widths; CI's software adapter checks both against
# PyTorch on every commit.
mkdir -p "$out/models"
for m in models/glam-* models/qwen3_5-0.8b models/qwen3-0.6b models/siglip2-base-patch16-224; do
  case $m in models/glam-hard | models/glam-hard-256) continue ;; esac
  mkdir -p "$out/$m"
  find "$m" -maxdepth 1 -type f -exec cp {} "$out/$m/" \;
done
cmp -s models/glam-hard/config.json models/glam-tiny/config.json ||
  { echo "gpu_bundle: glam-hard's config.json is no longer glam-tiny's; bundle it" >&2; exit 1; }
cp scripts/bench_transformers.py scripts/gemm_ceiling.py scripts/gpu_summary.py "$out/scripts/"
cp scripts/gpu_check.sh "$out/"
{
  echo "commit $(git rev-parse HEAD 2>/dev/null || echo unknown)$(git diff --quiet 2>/dev/null || echo ' (with local changes)')"
  echo "built $(date -u +%Y-%m-%dT%H:%M:%SZ) by $(rustc --version)"
  echo "vulkan loader $(dpkg-query -W -f='${Version}' libvulkan1)"
} > "$out/MANIFEST"
size=$(du -sb "$out" | cut -f1)
echo "gpu bundle: $out, $((size >> 20)) MiB of at most 64 MiB"
du -sh "$out"/bin/* "$out/lib" "$out/models" "$out/tests"
[ "$size" -le "$limit" ] || { echo "gpu_bundle: $size bytes is over the 64 MiB limit" >&2; exit 1; }
