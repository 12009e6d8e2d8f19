#!/usr/bin/env bash
# Installs the Debian 12 packages topo_em needs to build, test and run its demo.
# Idempotent: one progress line (stderr) and nothing else when everything is present; prints
# apt's log on failure.
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/progress.sh"

packages=(
  build-essential cmake catkin ros-core-dev libnodeletlib-dev libnodeletlib-tools
  librviz-dev rviz librostest-dev python3-rostest libtf2-ros-dev libeigen3-dev
  librosbag-dev python3-rosbag python3-roslaunch rosbash libgtest-dev
  ros-sensor-msgs ros-nav-msgs python3-sensor-msgs python3-geometry-msgs
  python3-nav-msgs python3-tf2-msgs python3-diagnostic-msgs python3-gencpp
  libdiagnostic-updater-dev libmessage-filters-dev libangles-dev
  libtf2-eigen-dev libtf2-geometry-msgs-dev libtf2-sensor-msgs-dev
  libdynamic-reconfigure-config-init-mutex-dev python3-dynamic-reconfigure
  libyaml-cpp-dev zlib1g-dev python3-numpy python3-scipy python3-matplotlib python3-pil python3-yaml python3-setuptools
  xvfb imagemagick clang-14 libclang-rt-14-dev
)
if [ "${TOPO_EM_BENCH_DEPS:-0}" = 1 ]; then
  packages+=(python3-sklearn python3-threadpoolctl libopencv-dev)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  progress "packages: all ${#packages[@]} installed"
  exit 0
fi

sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
log=$(mktemp /tmp/topo_em_apt.XXXXXX.log)
progress "installing packages: ${#missing[@]} of ${#packages[@]} missing (apt-get, a few minutes on a bare machine; log: $log)"
if ! { $sudo apt-get update -qq && \
       DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
  echo "setup.sh: apt-get failed installing: ${missing[*]}" >&2
  tail -n 40 "$log" >&2
  exit 1
fi
rm -f "$log"
