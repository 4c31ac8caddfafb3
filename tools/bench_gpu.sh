#!/usr/bin/env bash
# The GPU module by bounding level (the paper's Table 3: time by triangle count, two-pass
# against single-pass) and its readback (Table 2), with the cpu distance source beside them,
# over a generated fBm terrain along configs/paths/flyover.toml at 800x600, sequential, runs
# interleaved round by round. Prints medians: distance-stage ms, raster's cells a ray after it,
# submit-to-fence and readback ms of the module's last frame.
# Usage: tools/bench_gpu.sh [SIZE] [FRAMES] [ROUNDS] [LEVELS]   (defaults 16384, 6, 2, "4 5 6 7 8")
# Needs a Vulkan device (lavapipe: tools/setup.sh installs it) and python3 for the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-16384}
frames=${2:-6}
rounds=${3:-2}
levels=${4:-4 5 6 7 8}
command -v python3 >/dev/null || { echo "bench_gpu: python3 is needed for the summary (apt-get install python3)" >&2; exit 1; }
cargo build --release --locked -p heightcast >/dev/null
bin=target/release/heightcast
dir=out/bench/gpu
mkdir -p "$dir"
pack=out/bench/fbm_$size.hcf
[ -f "$pack" ] || "$bin" gen --size "$size" --kind fbm --seed 1 -o "$pack" >/dev/null
sources=("two-pass:--distance vulkan --gpu-variant two-pass" "single-pass:--distance vulkan --gpu-variant single-pass" "cpu:--distance cpu")
for r in $(seq "$rounds"); do
  for l in $levels; do
    for s in "${sources[@]}"; do
      name=${s%%:*}; flags=${s#*:}
      # shellcheck disable=SC2086
      "$bin" render "$pack" --path configs/paths/flyover.toml --frames "$frames" --sink null \
        --method raster --level "$l" --sequential $flags --stats-json "$dir/$name.$l.$r.json" >/dev/null
    done
  done
  echo "  round $r done"
done
python3 - "$dir" "$rounds" "$levels" <<'PY'
import json, statistics as st, sys
d, rounds, levels = sys.argv[1], int(sys.argv[2]), sys.argv[3].split()
runs = lambda n, l: [json.load(open(f"{d}/{n}.{l}.{r}.json")) for r in range(1, rounds + 1)]
first = runs("two-pass", levels[0])[0]
print(f"device: {first['device']}; {first['size'][0]}x{first['size'][1]}, {first['threads']} casting threads")
print(f"{'level':>5} {'triangles':>10} | {'two-pass ms':>11} {'cells':>6} {'fence ms':>9} {'readback':>9} | {'single ms':>9} {'cells':>6} {'fence ms':>9} | {'cpu ms':>7} {'cells':>6}")
for l in levels:
    t, s, c = runs("two-pass", l), runs("single-pass", l), runs("cpu", l)
    med = lambda xs, f: st.median(f(x) for x in xs)
    dist = lambda x: x["stages"]["distance"]["median"]
    cells = lambda x: x["cells_per_ray"]
    fence = lambda x: (x.get("gpu_last_frame") or {}).get("submit_to_fence_ms", 0.0)
    rb = lambda x: (x.get("gpu_last_frame") or {}).get("readback_ms", 0.0)
    tri = (t[0].get("gpu_last_frame") or {}).get("triangles", 0)
    print(f"{l:>5} {tri:>10} | {med(t, dist):11.1f} {med(t, cells):6.1f} {med(t, fence):9.1f} {med(t, rb):9.2f} | {med(s, dist):9.1f} {med(s, cells):6.1f} {med(s, fence):9.1f} | {med(c, dist):7.1f} {med(c, cells):6.1f}")
PY
