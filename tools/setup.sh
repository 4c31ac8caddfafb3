#!/usr/bin/env bash
# Shared set-up for the README's two commands: checks for what the build needs and installs
# what is missing, saying what it installs. Sourced, not run.
set -euo pipefail

# System packages the project needs at build, test or run time (Debian names): the Vulkan
# loader, Mesa's lavapipe (a Vulkan device on the CPU, so the GPU module runs and is tested
# without a GPU) and the Khronos validation layer the tests run under; DejaVu Sans, the font
# of `heightcast bench`'s plots (read at run time, so no font library is linked); a virtual X
# display (xvfb) and xwd (x11-apps), with which the viewer is tested for real; the X
# libraries the viewer's window (winit) opens at run time; and tmux, the terminal the
# profiler's UI is tested in.
HEIGHTCAST_APT_PACKAGES=(libvulkan1 mesa-vulkan-drivers vulkan-validationlayers fonts-dejavu-core xvfb x11-apps
  libx11-6 libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0 tmux)

hc_need_cargo() {
  if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
  fi
  if ! command -v cargo >/dev/null 2>&1; then
    echo "setup: cargo not found. Install Rust 1.95 or newer (https://rustup.rs), then run this again." >&2
    exit 1
  fi
  local v
  v=$(rustc --version | awk '{print $2}')
  local major minor
  major=${v%%.*}; minor=${v#*.}; minor=${minor%%.*}
  if [ "$major" -lt 1 ] || { [ "$major" -eq 1 ] && [ "$minor" -lt 95 ]; }; then
    echo "setup: rustc $v is too old (the workspace needs 1.95 or newer: rust-version in Cargo.toml)." >&2
    exit 1
  fi
  echo "setup: using $(cargo --version)"
}

hc_need_apt_packages() {
  local missing=()
  for p in "${HEIGHTCAST_APT_PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    echo "setup: system packages present (${HEIGHTCAST_APT_PACKAGES[*]:-none needed})"
    return
  fi
  echo "setup: installing missing system packages: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
}
