#!/usr/bin/env bash
# Installs the Debian 12 packages jointlimits needs to build, test and benchmark.
# The one place where dependencies are listed: README and .ci/run both call it.
# clang-14 and libclang-rt-14-dev are Debian's packages for libFuzzer (the coverage-guided
# fuzzer the fuzz targets use); everything else is the chosen set.
set -euo pipefail
packages=(
  build-essential cmake git
  libeigen3-dev libcli11-dev nlohmann-json3-dev libnanoflann-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  clang-14 libclang-rt-14-dev   # libFuzzer and sanitizers for scripts/fuzz.sh
  libnlopt-cxx-dev              # NLopt's SLSQP: an independent constrained optimum in the solver's tests (tests only)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -eq 0 ]; then
  echo "install-deps: all packages present"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
