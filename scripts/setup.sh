#!/usr/bin/env bash
# Installs what building and testing mavfleet needs on a fresh Debian machine with Rust and
# Python: cmake and libclang-dev for the HiGHS build (highs-sys runs cmake and bindgen),
# chromium and chromium-driver for the live map's browser test.
# Also creates .venv with pymavlink for the independent simulated vehicle in sitl/ and the
# tlog reader, shapely + geojson (the independent GeoJSON readers of tests/it/formats.rs), and
# OR-Tools for the routing peer of `mavfleet bench --scale` (tests do not need it).
# Idempotent: does nothing when everything is already there.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
command -v cmake >/dev/null 2>&1 || need+=(cmake)
if ! ls /usr/lib/llvm-*/lib/libclang.so* /usr/lib/x86_64-linux-gnu/libclang*.so* >/dev/null 2>&1; then
  need+=(libclang-dev)
fi
# Chromium and its WebDriver for the live map's browser test (tests/it/live.rs).
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v chromedriver >/dev/null 2>&1 || need+=(chromium-driver)
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]} from Debian's packages" >&2
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi

# The pymavlink vehicle and ground station in sitl/ run from this venv (pinned version).
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import pymavlink" >/dev/null 2>&1; then
  echo "setup: creating .venv with pymavlink" >&2
  python3 -m venv .venv
  .venv/bin/pip install -q "pymavlink==2.4.50"
fi

# OR-Tools' routing solver, the peer of `mavfleet bench --scale` (scripts/ortools_peer.py).
if ! .venv/bin/python -c "import ortools" >/dev/null 2>&1; then
  echo "setup: installing ortools into .venv" >&2
  .venv/bin/pip install -q "ortools==9.15.6755"
fi

# Independent GeoJSON readers for the format tests (pinned versions).
if ! .venv/bin/python -c "import shapely, geojson" >/dev/null 2>&1; then
  echo "setup: installing shapely and geojson into .venv" >&2
  .venv/bin/pip install -q "shapely==2.2.0" "geojson==3.3.0"
fi
