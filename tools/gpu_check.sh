#!/usr/bin/env bash
# The GPU module on a real GPU (issue 30, item 5), in two halves:
#
#   tools/gpu_check.sh prepare   here, with the toolchain and the package mirrors: builds the
#                                release binary and the Vulkan tests' binaries (stripped) into
#                                .gpucheck/, and downloads the Vulkan loader's .debs into .gl/
#                                (both git-ignored through .git/info/exclude). Prints the
#                                device call to make.
#   tools/gpu_check.sh run       on the machine with the GPU (no network, no toolchain), from
#                                the repository root with .gpucheck and .gl carried: unpacks the
#                                loader, lists the devices, runs the Vulkan tests' binaries with
#                                CI=1 (a missing device fails them) and `heightcast bench
#                                --sections frames` (whole frames by source: the GPU module,
#                                auto, tiles, quadtree, oracle) at 4096^2 and 16384^2 with 2
#                                threads and with every core (GPU_CHECK_SIZES overrides the
#                                sizes). Under 8 minutes on 16 cores; the tests' log and the
#                                bench reports land in $OUT (or out/gpu_check).
#
# The build and the tests never depend on this script or on a GPU.
set -euo pipefail
cd "$(dirname "$0")/.."
here=.gpucheck
# The Vulkan tests: the module against its CPU twins, the pipeline over it, sessions choosing it.
tests=("hc-gpu:vulkan" "hc-gpu:precision" "hc-gpu:objects" "hc-pipeline:equal" "hc-session:auto_source" "hc-session:objects")

prepare() {
  command -v python3 >/dev/null || { echo "gpu_check: python3 is needed (apt-get install python3)" >&2; exit 1; }
  command -v strip >/dev/null || { echo "gpu_check: strip is needed (apt-get install binutils)" >&2; exit 1; }
  grep -qx '/.gpucheck/' .git/info/exclude 2>/dev/null || echo /.gpucheck/ >>.git/info/exclude
  grep -qx '/.gl/' .git/info/exclude 2>/dev/null || echo /.gl/ >>.git/info/exclude
  rm -rf "$here" && mkdir -p "$here/tests"
  cargo build --release --locked -p heightcast
  cp target/release/heightcast "$here/heightcast" && strip "$here/heightcast"
  args=()
  for t in "${tests[@]}"; do args+=(-p "${t%%:*}" --test "${t#*:}"); done
  cargo test --release --locked --no-run --message-format=json "${args[@]}" >"$here/build.json"
  python3 - "$here" <<'PY'
import json, shutil, sys, os
here = sys.argv[1]
for line in open(f"{here}/build.json"):
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["kind"] == ["test"]:
        crate = os.path.basename(os.path.dirname(m["manifest_path"]))
        dst = f"{here}/tests/{crate}_{m['target']['name']}"
        shutil.copy(m["executable"], dst)
        os.chmod(dst, 0o755)
PY
  rm "$here/build.json"
  strip "$here"/tests/*
  # The Vulkan loader and the GL vendor libraries, as the device notes say (amd64 debs).
  mkdir -p .gl /tmp/amd64/partial
  o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
  # shellcheck disable=SC2086
  apt-get $o update >/dev/null
  # shellcheck disable=SC2086
  (cd .gl && apt-get $o download libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2 >/dev/null)
  du -sh "$here" .gl
  echo "gpu_check: ready. On the GPU machine (device run, carry [\".gpucheck\", \".gl\"], timeout_s 600):"
  echo "  bash tools/gpu_check.sh run"
}

run() {
  [ -x "$here/heightcast" ] || { echo "gpu_check: $here/heightcast missing: run 'tools/gpu_check.sh prepare' first and carry $here" >&2; exit 1; }
  out=${OUT:-out/gpu_check}
  mkdir -p "$out"
  if [ -d .gl ] && ! ldconfig -p | grep -q libvulkan.so.1; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
  fi
  icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then
    export VK_DRIVER_FILES=$icd
    export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
  fi
  # The tests' validation layer is a dev package the GPU machine lacks: off there.
  export HC_NO_VALIDATION=1 CI=1
  echo "== machine: $(nproc) cores; $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-)"
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
  rc=0
  sizes=${GPU_CHECK_SIZES:-4096,16384}
  scratch=${TMPDIR:-/tmp}/gpu_check
  rm -rf "$scratch" && mkdir -p "$scratch"
  echo "== Vulkan tests (CI=1: a missing device fails); logs in tests.log"
  : >"$out/tests.log"
  for t in "$here"/tests/*; do
    name=$(basename "$t")
    log="$scratch/test_$name.log"
    if timeout 120 "$t" --test-threads=1 >"$log" 2>&1; then
      echo "  $name: $(grep -E '^test result' "$log" | tail -1)"
    else
      rc=1
      echo "  $name: FAILED"; tail -20 "$log"
    fi
    { echo "==== $name"; cat "$log"; } >>"$out/tests.log"
  done
  echo "== whole frames by source (bench --sections frames), sizes $sizes"
  for threads in 2 "$(nproc)"; do
    b="$scratch/frames_t$threads"
    if timeout 240 "$here/heightcast" bench --sections frames --sizes "$sizes" --rounds 1 \
        --threads "$threads" --out "$b" >"$b.log" 2>&1; then
      cp "$b/report.md" "$out/report_t$threads.md"
      sed -n '/## Whole frames by distance source/,/^## Fields/p' "$b/report.md" | sed '$d'
    else
      rc=1
      echo "  bench with $threads threads: FAILED or out of time"; tail -20 "$b.log"
    fi
  done
  rm -rf "$scratch"
  exit $rc
}

case "${1:-}" in
  prepare) prepare ;;
  run) run ;;
  *) echo "usage: tools/gpu_check.sh prepare|run" >&2; exit 2 ;;
esac
