#!/usr/bin/env bash
# Frames per second along the benchmark camera path (configs/paths/flyover.toml) over a
# generated fBm terrain, 800x600, null sink: pipelined vs sequential, 1 and 2 casting threads,
# configurations interleaved round by round so that machine drift hits them alike. Prints a
# table of medians, the stage balance and the scaling from 1 to 2 threads; the per-frame
# statistics stay in out/bench/pipeline/ (JSON lines, the profiler's format).
# Usage: [DISTANCE=cpu|vulkan|auto] tools/bench_pipeline.sh [SIZE] [FRAMES] [ROUNDS] [METHODS]
#        (defaults cpu, 16384, 24, 3, "raster hybrid"). Needs python3 for the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-16384}
frames=${2:-24}
rounds=${3:-3}
methods=${4:-raster hybrid}
distance=${DISTANCE:-cpu}
command -v python3 >/dev/null || { echo "bench_pipeline: python3 is needed for the summary (apt-get install python3)" >&2; exit 1; }
cargo build --release --locked -p heightcast >/dev/null
bin=target/release/heightcast
dir=out/bench/pipeline
mkdir -p "$dir"
pack=out/bench/fbm_$size.hcf
[ -f "$pack" ] || "$bin" gen --size "$size" --kind fbm --seed 1 -o "$pack" >/dev/null
# name: flags. "seq" runs the stages one after the other (the distance stage then on as many
# threads as the casters); "pipe" overlaps them, the distance stage on the GPU/display thread.
configs=(
  "seq-1:--sequential --threads 1 --distance-threads 1"
  "pipe-1:--threads 1 --distance-threads 1"
  "seq-2:--sequential --threads 2 --distance-threads 2"
  "pipe-2:--threads 2 --distance-threads 1"
  "pipe-2d2:--threads 2 --distance-threads 2"
)
echo "bench_pipeline: $size^2, $frames frames a run, $rounds rounds, methods: $methods, distance: $distance ($(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))"
for r in $(seq "$rounds"); do
  for m in $methods; do
    for c in "${configs[@]}"; do
      name=${c%%:*}; flags=${c#*:}
      # shellcheck disable=SC2086
      "$bin" render "$pack" --path configs/paths/flyover.toml --frames "$frames" --sink null \
        --method "$m" --distance "$distance" $flags --stats-json "$dir/$m.$name.$r.json" --stats-jsonl "$dir/$m.$name.$r.jsonl" >/dev/null
    done
  done
  echo "  round $r done"
done
python3 - "$dir" "$rounds" "$methods" "${configs[@]}" <<'PY'
import json, statistics as st, sys
d, rounds, methods, configs = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(), [c.split(":")[0] for c in sys.argv[4:]]
med = st.median
for m in methods:
    print(f"\n{m}: medians over {rounds} rounds (per-frame medians within a run; the first frame of a run is dropped)")
    print(f"{'config':<9} {'fps':>6} {'distance ms':>12} {'cast ms':>8} {'interval ms':>12} {'cast idle':>10} {'gpu idle':>9}  bound (distance/cast/display)")
    fps = {}
    cast = {}
    for c in configs:
        runs = []
        for r in range(1, rounds + 1):
            lines = [json.loads(l) for l in open(f"{d}/{m}.{c}.{r}.jsonl")][1:]
            summary = json.load(open(f"{d}/{m}.{c}.{r}.json"))
            iv = sum(x["interval_ms"] for x in lines)
            runs.append(dict(
                fps=summary["fps"],
                dist=med(x["distance_ms"] for x in lines),
                cast=med(x["cast_ms"] for x in lines),
                interval=med(x["interval_ms"] for x in lines),
                cast_idle=sum(x["cast_idle_ms"] for x in lines) / iv,
                gpu_idle=sum(x["gpu_thread_idle_ms"] for x in lines) / iv,
                bound=[sum(x["bound"] == s for x in lines) for s in ("distance", "cast", "display")],
            ))
        g = lambda k: med(x[k] for x in runs)
        fps[c], cast[c] = g("fps"), g("cast")
        b = [sum(x["bound"][i] for x in runs) for i in range(3)]
        print(f"{c:<9} {g('fps'):6.2f} {g('dist'):12.1f} {g('cast'):8.1f} {g('interval'):12.1f} {100*g('cast_idle'):9.0f}% {100*g('gpu_idle'):8.0f}%  {b[0]}/{b[1]}/{b[2]}")
    if all(k in fps for k in ("seq-1", "seq-2", "pipe-1", "pipe-2")):
        print(f"scaling 1 -> 2 casting threads: cast stage {cast['seq-1']/cast['seq-2']:.2f}x, "
              f"sequential fps {fps['seq-2']/fps['seq-1']:.2f}x, pipelined fps {fps['pipe-2']/fps['pipe-1']:.2f}x; "
              f"pipelined / sequential: {fps['pipe-1']/fps['seq-1']:.2f}x at 1 thread, {fps['pipe-2']/fps['seq-2']:.2f}x at 2")
PY
