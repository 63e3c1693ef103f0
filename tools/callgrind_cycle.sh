#!/usr/bin/env bash
# Instructions per control cycle of `wbc control bench`, counted by valgrind's callgrind:
# the model update (compute_all_terms) and the hierarchy (Hierarchy::control + spectra), per
# call, and their ratio. Unlike the clock on a shared host, the count is the same in every
# run, so two builds can be compared on it to a fraction of a per cent. It is not time:
# latency chains (divisions, square roots) cost cycles that it does not show.
# usage: tools/callgrind_cycle.sh [CYCLES=1000]   (WBC=<binary> to count another build)
set -euo pipefail
cd "$(dirname "$0")/.."
CYCLES=${1:-1000}
command -v valgrind >/dev/null || { echo "callgrind_cycle: valgrind is not installed" >&2; exit 1; }
if [ -z "${WBC:-}" ]; then
  cargo build --release -q -p tools
  WBC=target/release/wbc
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" "$WBC" control bench \
  --cycles "$CYCLES" >/dev/null 2>"$out/log" || { cat "$out/log" >&2; exit 1; }
# The bench's calls into each function ("=> file:function (N x)": inclusive cost, N calls).
callgrind_annotate --inclusive=yes "$out/cg.out" | awk '
  function add(name, line,    n, c) {
    c = $1; gsub(",", "", c)
    n = line; sub(/.*\(/, "", n); sub(/x\).*/, "", n); gsub(",", "", n)
    if (!(name in seen)) { ir[name] = c; calls[name] = n; seen[name] = 1 }
  }
  /=> .*dynamics::compute_all_terms \(/ { add("update", $0) }
  /=> .*Hierarchy::control \(/ { add("control", $0) }
  /=> .*Hierarchy::spectra \(/ { add("spectra", $0) }
  END {
    if (!("update" in seen) || !("control" in seen) || !("spectra" in seen)) {
      print "callgrind_cycle: a function was not found in the profile" > "/dev/stderr"; exit 1
    }
    u = ir["update"] / calls["update"]; h = (ir["control"] + ir["spectra"]) / calls["control"]
    printf "instructions per call, %d calls (both behaviors, warm-up included)\n", calls["update"]
    printf "  model update (compute_all_terms)        %9.0f\n", u
    printf "  hierarchy (control + spectra)           %9.0f\n", h
    printf "    of which spectra                      %9.0f\n", ir["spectra"] / calls["spectra"]
    printf "  hierarchy / model update                %9.2fx\n", h / u
  }'
