#!/usr/bin/env bash
# Casting time of every traversal method on one generated terrain, 800x600, one thread,
# methods interleaved round by round so that machine drift hits them alike.
# Usage: [LEVEL=3] tools/bench_methods.sh [SIZE] [ROUNDS]   (defaults 4096, 3): a table of medians.
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-4096}
rounds=${2:-3}
cargo build --release --locked -p heightcast >/dev/null
bin=target/release/heightcast
mkdir -p out/bench
pack=out/bench/fbm_$size.hcf
[ -f "$pack" ] || "$bin" gen --size "$size" --kind fbm --seed 1 -o "$pack" >/dev/null
methods="naive coherence quadtree raster hybrid oracle"
level=${LEVEL:-3}
for r in $(seq "$rounds"); do
  for m in $methods; do
    "$bin" render "$pack" --method "$m" --level "$level" --threads 1 --frames 1 -o "out/bench/$m.png" --stats-json "out/bench/$m.$r.json" >/dev/null
  done
done
printf '%-10s %12s %12s %12s %10s\n' method "cast ms" "distance ms" "total ms" cells/ray
for m in $methods; do
  python3 - "$m" "$rounds" <<'PY'
import json, sys, statistics
m, rounds = sys.argv[1], int(sys.argv[2])
runs = [json.load(open(f"out/bench/{m}.{r}.json")) for r in range(1, rounds + 1)]
med = lambda k: statistics.median(x["stages"][k]["median"] for x in runs)
print(f"{m:<10} {med('cast'):12.1f} {med('distance'):12.1f} {med('total'):12.1f} {runs[0]['cells_per_ray']:10.1f}")
PY
done
