#!/bin/sh
# seeds.sh FIRST LAST OUT: the seed probe for each seed, one at a time (run from its folder, after build.sh seedprobe.cpp)
for s in $(seq $1 $2); do ./seedprobe $s >> $3 2>&1; done
echo done >> $3
