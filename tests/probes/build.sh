#!/bin/sh
# build.sh X.cpp [BUILD [SRC [OUT]]]: the probe linked against BUILD's library (default: this
# checkout's build/), with SRC's headers; into OUT (default BUILD/probes/X).
set -e
SRC=${3:-$(cd "$(dirname "$0")/../.." && pwd)}; B=${2:-$SRC/build}
OUT=${4:-$B/probes/$(basename "${1%.cpp}")}
mkdir -p "$(dirname "$OUT")"
g++ -O3 -DNDEBUG -march=native -ffp-contract=off -fopenmp -std=c++20 -DFMT_SHARED -DTOML_HEADER_ONLY=0 -DTOML_SHARED_LIB=1 \
  -I$SRC/tests -I$SRC/src -I$SRC -isystem /usr/include/hdf5/serial -isystem /usr/include/eigen3 \
  "$1" -o "$OUT" $B/src/libtangle_core.a /usr/lib/x86_64-linux-gnu/hdf5/serial/libhdf5.so /usr/lib/x86_64-linux-gnu/libccd.so.2.0 \
  /usr/lib/x86_64-linux-gnu/libfmt.so.9.1.0 /usr/lib/x86_64-linux-gnu/libtomlplusplus.so -lz -lm -ldl -lpthread
