#!/usr/bin/env bash
# Prepares (here) and runs (on the device machine) the GPU benchmark as one script.
#
#   bash benches/gpu_device.sh prepare   # here: builds the release bench binary into .gpubench/
#                                        # and puts the Vulkan loader into .gl/ (the package, or
#                                        # else this machine's own libvulkan.so.1)
#   bash benches/gpu_device.sh run [ARGS] # there (or here, on lavapipe): uses .gl/ if the machine
#                                        # lacks a loader, runs the binary with ARGS (default:
#                                        # every case, f64 and f32, kernels timed), writes
#                                        # $OUT/gpu.json; fails if a blow-up went undetected
#                                        # or f64 parity with the core was lost
#
# Each run prints, per case, particle-steps/s beside the counted figures (dispatches a step,
# bytes held a particle, bytes moved a particle-step and the bandwidth they imply) and, where
# the adapter offers timestamp queries, the time of each kernel of one step.
#
# The device machine has no Rust toolchain: carry `.gpubench` and `.gl` (each ignores itself
# for git with a `.gitignore` of `*`).
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  prepare)
    mkdir -p .gpubench .gl
    echo '*' > .gpubench/.gitignore
    echo '*' > .gl/.gitignore
    exe=$(cargo bench -p spherocyl-gpu --bench gpu --no-run --message-format=json 2>/dev/null \
      | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("target", {}).get("name") == "gpu" and m.get("executable"):
        print(m["executable"])')
    # Stripped: the working tree that travels to the device is limited to 64 MiB.
    strip -o .gpubench/gpu-bench "$exe"
    echo "bench binary: .gpubench/gpu-bench ($(du -h .gpubench/gpu-bench | cut -f1))"
    if [ -z "$(ls .gl/*.deb .gl/lib/libvulkan.so.1 2>/dev/null)" ]; then
      o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
      mkdir -p /tmp/amd64/partial
      if ! { apt-get $o update -qq && (cd .gl && apt-get $o download libvulkan1); } 2>/dev/null; then
        # No package index here: this machine's own loader.
        loader=$(ldconfig -p | awk '/libvulkan.so.1 / {print $NF; exit}')
        mkdir -p .gl/lib
        cp -L "$loader" .gl/lib/libvulkan.so.1
      fi
    fi
    ls -R .gl
    ;;
  run)
    shift
    if ! ldconfig -p | grep -q 'libvulkan.so.1 '; then
      if ls .gl/*.deb >/dev/null 2>&1; then
        for f in .gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
      else
        export LD_LIBRARY_PATH="$PWD/.gl/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
      fi
    fi
    if [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ]; then
      export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    fi
    export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
    out="${OUT:-target}"
    mkdir -p "$out"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null || true
    if [ $# -eq 0 ]; then set -- --timestamps; fi
    .gpubench/gpu-bench --json "$out/gpu.json" "$@"
    ;;
  *)
    echo "usage: $0 prepare | run [--quick] [--precision f64|f32|both] [--steps S] [--timestamps]" >&2
    exit 2
    ;;
esac
