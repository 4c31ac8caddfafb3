#!/usr/bin/env bash
# The main job on a fresh machine: set up, build in release, preprocess the bundled Puget
# Sound DEM into a pack, show what is in it, render a first image with the CPU caster, then fly
# the benchmark camera path through the pipeline, writing the frames and their statistics;
# then ask the profiler which stage bounds the frame rate, and open the viewer when a display
# is present.
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/setup.sh
hc_need_cargo
hc_need_apt_packages
cargo build --release --locked -p heightcast
mkdir -p out
bin=target/release/heightcast
# Puget Sound: 16-bit heights in decimetres, 160 m between samples (see data/README.md).
"$bin" prep data/ps_height_1k.png --cell 160 --z-scale 0.1 -o out/puget_sound.hcf
"$bin" info out/puget_sound.hcf --verify
# The scene (configs/puget_sound.toml: fog, traced shadows), 800x600, the paper's method
# (raster: each ray starts where the distance stage says; --distance auto: the GPU module on a
# real GPU, else the tiles source, each casting job rasterizing its tile's starts).
"$bin" render configs/puget_sound.toml --method raster -o out/puget_sound.png --stats-json out/puget_sound.json
# 24 frames along configs/paths/flyover.toml through the pipeline (the GPU module's distance
# stage on its own thread where there is one, casting on the job system), every frame a PNG,
# every frame's stage times and tile timings a JSON line (the profiler's input).
mkdir -p out/puget_flyover
"$bin" render configs/puget_sound.toml --method raster --path configs/paths/flyover.toml --frames 24 \
  --out-dir out/puget_flyover --stats-jsonl out/puget_flyover/stats.jsonl --stats-json out/puget_flyover/summary.json
echo "image: out/puget_sound.png, timings: out/puget_sound.json"
echo "flight: out/puget_flyover/frame_000NN.png, per-frame statistics: out/puget_flyover/stats.jsonl"
# Objects on the terrain: 300 textured Spot cows and a teapot (1.8M triangles, one BVH), cast
# with the terrain in one frame, their proxies bounding them in the distance stage.
"$bin" render configs/puget_objects.toml --method raster -o out/puget_objects.png --stats-json out/puget_objects.json
echo "objects: out/puget_objects.png, timings: out/puget_objects.json"
# The profiler over that flight's statistics, headless: which stage bounds the frame rate.
"$bin" profile --replay out/puget_flyover/stats.jsonl --headless --json out/puget_flyover/profile.json
echo "verdict: out/puget_flyover/profile.json; in a terminal, watch it live: $bin profile configs/puget_sound.toml --method raster"
# The viewer: fly over the scene in a window when there is a display (F1 lists the keys).
if [ -n "${DISPLAY:-}" ]; then
  echo "opening the viewer on configs/puget_sound.toml (F1: keys, Escape: quit)"
  "$bin" view configs/puget_sound.toml --method raster
else
  echo "no display (DISPLAY is unset): to fly over Puget Sound, run on a desktop"
  echo "  $bin view configs/puget_sound.toml --method raster"
  echo "or under a virtual display: Xvfb :99 & DISPLAY=:99 $bin view configs/puget_sound.toml --script SCRIPT"
fi
