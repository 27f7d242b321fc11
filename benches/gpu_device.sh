#!/usr/bin/env bash
# Prepares (here) and runs (on the device machine) the GPU benchmark as one script.
#
#   bash benches/gpu_device.sh prepare   # here: builds the release bench binary into .gpubench/
#                                        # and downloads the Vulkan loader packages into .gl/
#   bash benches/gpu_device.sh run [ARGS] # there (or here, on lavapipe): unpacks the loader if
#                                        # the machine lacks one, runs the binary with ARGS
#                                        # (default: every case, f64 and f32), writes $OUT/gpu.json
#
# The device machine has no Rust toolchain: carry `.gpubench` and `.gl` (both ignored by git).
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  prepare)
    grep -qx '/.gpubench/' .git/info/exclude 2>/dev/null || echo '/.gpubench/' >> .git/info/exclude
    grep -qx '/.gl/' .git/info/exclude 2>/dev/null || echo '/.gl/' >> .git/info/exclude
    exe=$(cargo bench -p spherocyl-gpu --bench gpu --no-run --message-format=json 2>/dev/null \
      | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("target", {}).get("name") == "gpu" and m.get("executable"):
        print(m["executable"])')
    mkdir -p .gpubench
    # Stripped: the working tree that travels to the device is limited to 64 MiB.
    strip -o .gpubench/gpu-bench "$exe"
    echo "bench binary: .gpubench/gpu-bench ($(du -h .gpubench/gpu-bench | cut -f1))"
    if [ ! -d .gl ] || [ -z "$(ls .gl/*.deb 2>/dev/null)" ]; then
      o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
      mkdir -p .gl /tmp/amd64/partial
      apt-get $o update -qq
      (cd .gl && apt-get $o download libvulkan1)
    fi
    ls .gl
    ;;
  run)
    shift
    if ! ldconfig -p | grep -q libvulkan.so.1; then
      for f in .gl/*.deb; do dpkg -x "$f" /; done
      ldconfig
    fi
    if [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ]; then
      export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    fi
    export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
    out="${OUT:-target}"
    mkdir -p "$out"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null || true
    .gpubench/gpu-bench --json "$out/gpu.json" "$@"
    ;;
  *)
    echo "usage: $0 prepare | run [--quick] [--precision f64|f32|both] [--steps S]" >&2
    exit 2
    ;;
esac
