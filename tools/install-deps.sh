#!/usr/bin/env bash
# Installs every Debian 12 package that sphered's build, tests and tools need.
# Idempotent; run as root (or with sudo). Safe to run on a fresh machine.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends \
  build-essential cmake ninja-build pkg-config git ca-certificates \
  libopencv-dev libpng-dev libeigen3-dev libyaml-cpp-dev libspdlog-dev libfmt-dev \
  libaravis-dev aravis-tools libusb-1.0-0-dev libglib2.0-dev \
  libmodbus-dev libsystemd-dev systemd \
  libgtest-dev libgmock-dev googletest libbenchmark-dev \
  python3 python3-numpy python3-pymodbus python3-yaml python3-matplotlib \
  python3-serial-asyncio mbpoll clang libclang-rt-14-dev
