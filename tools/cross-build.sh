#!/usr/bin/env bash
# Cross-build the companion binary for a companion board.
#
#   tools/cross-build.sh aarch64   # Raspberry Pi 4/5 (64-bit OS), Jetson, CM4
#   tools/cross-build.sh armv7     # Pi Zero 2 W / Pi 3 on a 32-bit OS
#
# Needs the Debian cross toolchain and the Rust target (the script says which is missing):
#   sudo apt-get install crossbuild-essential-arm64   # or crossbuild-essential-armhf
#   rustup target add aarch64-unknown-linux-gnu       # or armv7-unknown-linux-gnueabihf
# Output: target/<triple>/board/dynsoar (profile `board`: release, stripped), built without the
# plotting extras (FEATURES below). With --smoke it then runs the binary under qemu-user
# (apt-get install qemu-user): --version, params check on the shipped files and a short
# optimisation. CARGO_BUILD_JOBS limits the build's parallelism as usual.
set -euo pipefail
cd "$(dirname "$0")/.."
arch=${1:-}
smoke=0
[ "${2:-}" = "--smoke" ] && smoke=1
case "$arch" in
  aarch64|arm64) triple=aarch64-unknown-linux-gnu; cc=aarch64-linux-gnu-gcc; qemu=qemu-aarch64; sysroot=/usr/aarch64-linux-gnu; pkg=crossbuild-essential-arm64 ;;
  armv7|armhf)   triple=armv7-unknown-linux-gnueabihf; cc=arm-linux-gnueabihf-gcc; qemu=qemu-arm; sysroot=/usr/arm-linux-gnueabihf; pkg=crossbuild-essential-armhf ;;
  *) echo "usage: $0 aarch64|armv7 [--smoke]" >&2; exit 2 ;;
esac
command -v "$cc" >/dev/null || { echo "missing $cc: apt-get install $pkg" >&2; exit 1; }
rustup target list --installed 2>/dev/null | grep -qx "$triple" || { echo "missing Rust target: rustup target add $triple" >&2; exit 1; }
# The companion binary: MAVLink runtime and the command line, no plotting.
FEATURES=${FEATURES:-runtime,cli}
up=$(echo "$triple" | tr 'a-z-' 'A-Z_')
export "CARGO_TARGET_${up}_LINKER=$cc"
export "CC_${triple//-/_}=$cc"
cargo build --profile board --locked --target "$triple" --bin dynsoar --no-default-features --features "$FEATURES"
bin=${CARGO_TARGET_DIR:-target}/$triple/board/dynsoar
echo "built $bin ($(stat -c %s "$bin") bytes, stripped)"
if [ "$smoke" = 1 ]; then
  command -v "$qemu" >/dev/null || { echo "missing $qemu: apt-get install qemu-user" >&2; exit 1; }
  run() { "$qemu" -L "$sysroot" "$bin" "$@"; }
  run --version
  run params check params/*/*.toml
  out=${CARGO_TARGET_DIR:-target}/$triple/smoke-optimize.json
  t0=$(date +%s.%N)
  run optimize --nodes 40 --json > "$out"
  t1=$(date +%s.%N)
  grep -q '"avg_net_power_w"' "$out"
  echo "optimize --nodes 40 --json under $qemu: $(awk "BEGIN { printf \"%.1f\", $t1 - $t0 }") s wall (emulated, not a board's speed)"
  echo "smoke test passed under $qemu"
fi
