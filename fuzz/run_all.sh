#!/usr/bin/env bash
# Runs every fuzz target in turn, one process each (-jobs=1 semantics), at nice 19 (FUZZ_NICE
# overrides it: on a quiet machine 0 gives the target a whole core), until
# RUNS executions or SECONDS seconds, whichever comes first, and prints one table row per
# target (BENCHMARKS.md, "Fuzzing the outside-data parsers"). Build first:
#   cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz build -s none -a
# (stable toolchain: RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass its -Z flags; -s none: the
# crates forbid unsafe code, so no sanitizer; -a: debug assertions, so integer overflow
# panics as in test builds.) Seed the corpora with fuzz/seed.sh first.
# Usage: fuzz/run_all.sh RUNS SECONDS [TARGET...]
set -uo pipefail
runs=$1
seconds=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
bin=$here/target/x86_64-unknown-linux-gnu/release
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(camera_info_yaml colmap_text session_yaml flowers_yaml bag_metadata_yaml
             mcap_bag launch_yaml params_yaml cdr_messages visits_service)
fi
mkdir -p "$here/logs" "$here/artifacts"
commit=$(git -C "$here" rev-parse --short HEAD)
for t in "${targets[@]}"; do
    mkdir -p "$here/corpus/$t" "$here/artifacts/$t"
    start=$(date +%s)
    nice -n "${FUZZ_NICE:-19}" "$bin/$t" "$here/corpus/$t" -runs="$runs" -max_total_time="$seconds" \
        -max_len=16384 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$here/artifacts/$t/" > "$here/logs/$t.log" 2>&1
    rc=$?
    end=$(date +%s)
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$here/logs/$t.log" | grep -o '[0-9]*$' | tail -1)
    crashes=$(find "$here/artifacts/$t" -type f | wc -l)
    echo "| $t | $commit | $((end - start)) s | ${execs:-?} | $crashes (exit $rc) |"
done
