#!/usr/bin/env bash
# Installs every Debian 12 package that sphered's build, tests and tools need.
# Idempotent; run as root (or with sudo). Safe to run on a fresh machine.
# Packaging (tests/package/): dpkg-dev (dpkg-shlibdeps for CPack), file (CPack
# finds the ELF files with it), lintian, man-db (man --warnings); the bring-up
# guide's arv-tool-0.8 is in aravis-tools-cli. The status page (src/http/):
# libcpp-httplib-dev (Debian builds it as a library whose header needs the
# OpenSSL, zlib and brotli headers); its tests: curl, chromium (headless), python3-pil,
# python3-prometheus-client (its text-format parser reads /metrics).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends \
  build-essential cmake ninja-build pkg-config git ca-certificates \
  libopencv-dev libpng-dev libjpeg62-turbo-dev libeigen3-dev libyaml-cpp-dev libspdlog-dev libfmt-dev \
  libaravis-dev aravis-tools libusb-1.0-0-dev libglib2.0-dev \
  libmodbus-dev libsystemd-dev systemd \
  libgtest-dev libgmock-dev googletest libbenchmark-dev nlohmann-json3-dev ccache \
  python3 python3-numpy python3-pymodbus python3-yaml python3-matplotlib python3-jsonschema \
  python3-serial-asyncio mbpoll clang clang-format-14 libclang-rt-14-dev \
  dpkg-dev file lintian man-db aravis-tools-cli \
  libcpp-httplib-dev libssl-dev zlib1g-dev libbrotli-dev curl chromium python3-pil \
  python3-prometheus-client
