#!/bin/bash
# Build the peers ubot_cli.bench_peers measures the 2v2 env against, each in a venv of its
# own under ANCHOR_DIR (default: out/peers), touching nothing system-wide:
#   rSoccer: rsoccer-gym 1.4 on rc-robosim 1.2 (C++ on ODE), built offline: rc-robosim's
#            CMakeLists would download pybind11 from GitHub, so the two diffs beside this
#            script make it use pip's pybind11 and an ODE unpacked from Debian's packages;
#   VMAS:    vmas 1.5.2 on torch 2.13.0 (this machine's local CPU build, installed first).
# Then each is checked by stepping one env. Usage: benchmarks/peers/build_peers.sh [ANCHOR_DIR]
# (`make peers` runs it). A peer already built is kept; delete its venv to build it again.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ANCHOR_DIR=$(mkdir -p "${1:-out/peers}" && cd "${1:-out/peers}" && pwd)
PYTHON=${PYTHON:-python3}
cd "$ANCHOR_DIR"

if [ ! -x rsoccer-venv/bin/python ] || ! rsoccer-venv/bin/python -c "import rsoccer_gym" 2>/dev/null; then
  echo "== rSoccer into $ANCHOR_DIR/rsoccer-venv"
  rm -rf rsoccer-venv src/rc-robosim-1.2-patched
  "$PYTHON" -m venv rsoccer-venv
  R=rsoccer-venv/bin
  $R/pip install -q --upgrade pip
  $R/pip download -q --no-deps rc-robosim==1.2 -d dl
  mkdir -p src && tar xzf dl/rc-robosim-1.2.tar.gz -C src
  cp -r src/rc-robosim-1.2 src/rc-robosim-1.2-patched
  if [ ! -d odeprefix ]; then
    (apt-get update -qq || true)
    mkdir -p debs && (cd debs && apt-get download libode-dev libode8 libccd2)
    for d in debs/*.deb; do dpkg -x "$d" odeprefix; done
  fi
  for diff in cmakelists.diff findode.diff; do
    sed "s#\$ANCHOR_DIR#$ANCHOR_DIR#g" "$HERE/$diff" | (cd src/rc-robosim-1.2-patched && patch -s -p0)
  done
  $R/pip install -q "pybind11<3" "scikit-build==0.19.1" ninja setuptools_scm wheel
  SKBUILD_CONFIGURE_OPTIONS="-Dpybind11_DIR=$($R/python -m pybind11 --cmakedir) -DCMAKE_BUILD_TYPE=Release" \
    $R/pip install -q --no-build-isolation --no-deps ./src/rc-robosim-1.2-patched
  $R/pip install -q rsoccer-gym==1.4
  $R/pip install -q protobuf==3.20.3  # rSoccer's generated files fail on newer protobuf
fi

if [ ! -x vmas-venv/bin/python ] || ! vmas-venv/bin/python -c "import vmas" 2>/dev/null; then
  echo "== VMAS into $ANCHOR_DIR/vmas-venv"
  rm -rf vmas-venv
  "$PYTHON" -m venv vmas-venv
  vmas-venv/bin/pip install -q --upgrade pip
  vmas-venv/bin/pip install -q torch==2.13.0
  vmas-venv/bin/pip install -q vmas==1.5.2 torch==2.13.0
fi

rsoccer-venv/bin/python "$HERE/check_rsoccer.py"
vmas-venv/bin/python "$HERE/check_vmas.py"
echo "peers ready: --rsoccer-python $ANCHOR_DIR/rsoccer-venv/bin/python --vmas-python $ANCHOR_DIR/vmas-venv/bin/python"
