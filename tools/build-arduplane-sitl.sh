#!/usr/bin/env bash
# Build ArduPlane's SITL binary (the real autopilot's simulator) from ArduPilot's sources, for
# the ArduPlane integration tests (`DYNSOAR_ARDUPLANE=<binary> cargo test --release --test
# arduplane`) and for flying the companion against it by hand.
#
# Usage: tools/build-arduplane-sitl.sh [WORKDIR] [GIT_REF]
#   WORKDIR  where the sources, the Python venv and the build go (default: ./arduplane-build)
#   GIT_REF  ArduPilot branch, tag or commit (default: master, i.e. ArduPlane 4.7.0-dev)
# Prints the path of the binary at the end (WORKDIR/ardupilot/build/sitl/bin/arduplane).
#
# Needs git, python3 (with venv), a C++ toolchain (g++ or clang++) and about 2 GB of disk;
# about 30 min on 2 cores. Set JOBS to change the build's parallelism (default: nproc).
#
# What it does:
#  1. clones ArduPilot and the submodules the SITL build needs, at the commits it pins
#     (modules/waf, modules/mavlink with pymavlink, modules/DroneCAN/*, modules/littlefs);
#  2. a Python venv with the build's generators: empy 3.3.4 (ArduPilot's templates do not
#     work with empy 4), pexpect, future, pymavlink, dronecan;
#  3. `waf configure --board sitl --disable-networking` (networking would need the lwip
#     submodule) and `waf plane`;
#  4. adds -Wno-unused-variable to the littlefs C flags: some compilers warn on
#     lfs_filebd.c and the build treats warnings as errors there.
set -euo pipefail

workdir=${1:-arduplane-build}
ref=${2:-master}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
repo_url=${ARDUPILOT_URL:-https://github.com/ArduPilot/ardupilot.git}

for tool in git python3; do
    if ! command -v "$tool" >/dev/null 2>&1; then
        echo "error: $tool is required" >&2
        exit 1
    fi
done
if ! command -v g++ >/dev/null 2>&1 && ! command -v clang++ >/dev/null 2>&1; then
    echo "error: a C++ compiler (g++ or clang++) is required" >&2
    exit 1
fi

mkdir -p "$workdir"
workdir=$(cd "$workdir" && pwd)
src="$workdir/ardupilot"
venv="$workdir/venv"

echo "== sources: $repo_url ($ref) -> $src"
if [ ! -d "$src/.git" ]; then
    # The build runs `git rev-parse`, so the tree must stay a git repository.
    git clone --filter=blob:none "$repo_url" "$src"
fi
git -C "$src" fetch --tags origin
git -C "$src" checkout --quiet "$ref"
if git -C "$src" rev-parse --verify --quiet "origin/$ref" >/dev/null; then
    git -C "$src" reset --quiet --hard "origin/$ref"
fi
submodules=(
    modules/waf
    modules/mavlink
    modules/DroneCAN/DSDL
    modules/DroneCAN/dronecan_dsdlc
    modules/DroneCAN/libcanard
    modules/DroneCAN/pydronecan
    modules/littlefs
)
git -C "$src" submodule sync --quiet
git -C "$src" submodule update --init --recursive --depth 1 "${submodules[@]}"

echo "== Python venv: $venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check \
    empy==3.3.4 pexpect future pymavlink dronecan
export PATH="$venv/bin:$PATH"

echo "== littlefs flags"
littlefs_py="$src/Tools/ardupilotwaf/littlefs.py"
if [ -f "$littlefs_py" ] && ! grep -q -- '-Wno-unused-variable' "$littlefs_py"; then
    # Append the flag after the first -Wno-* entry of littlefs's cflags list.
    if grep -q "'-Wno-" "$littlefs_py"; then
        sed -i "0,/'-Wno-/s//'-Wno-unused-variable', '-Wno-/" "$littlefs_py"
    else
        echo "warning: no -Wno- flag list found in $littlefs_py; building without the fix" >&2
    fi
fi

echo "== configure and build (jobs: $jobs)"
cd "$src"
python3 ./waf configure --board sitl --disable-networking --no-submodule-update
python3 ./waf plane -j"$jobs"

bin="$src/build/sitl/bin/arduplane"
if [ ! -x "$bin" ]; then
    echo "error: the build finished without $bin" >&2
    exit 1
fi
echo "== built: $bin"
"$bin" --help 2>&1 | head -n 3 || true
echo
echo "Run the ArduPlane integration tests with:"
echo "  DYNSOAR_ARDUPLANE=$bin cargo test --release --test arduplane"
