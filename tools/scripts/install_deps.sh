#!/usr/bin/env bash
# Installs everything MRIO needs to build, test and plot, from Debian bookworm's archive.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
PACKAGES=(
  build-essential cmake git pkg-config
  libeigen3-dev libceres-dev libsuitesparse-dev libpcl-dev
  libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  librosbag-storage-dev libsensor-msgs-dev libgeometry-msgs-dev libtf2-msgs-dev
  libnav-msgs-dev libstd-msgs-dev pluginlib-dev libclass-loader-dev librcpputils-dev
  libament-index-cpp-dev
  libroscpp-dev python3-roslaunch python3-rosbag
  python3-sensor-msgs python3-geometry-msgs python3-tf2-msgs
  python3-matplotlib python3-numpy
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install_deps: installing ${#missing[@]} packages: ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
