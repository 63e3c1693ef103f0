#!/usr/bin/env bash
# Two builds of `wbc` timed against each other on this noisy host: `wbc control bench` run
# alternately (A, B, A, B, ...) on one core, and for each pair and behavior the ratio B/A of
# the medians it prints. The host drifts between quiet and slow spells over minutes, which
# moves both builds of a pair alike, so the median of the paired ratios shows a change of a
# per cent or two that a comparison of separate runs cannot. Prints the median (and range)
# of B/A for the hierarchy, the support reduction, the model update, the whole cycle and
# the hierarchy / model update ratio.
# usage: tools/ab_bench.sh A_BINARY B_BINARY [PAIRS=10] [CYCLES=3000] [CPU=1]
set -euo pipefail
[ $# -ge 2 ] || { sed -n '2,9p' "$0" >&2; exit 2; }
a=$1 b=$2 pairs=${3:-10} cycles=${4:-3000} cpu=${5:-1}
for bin in "$a" "$b"; do
  [ -x "$bin" ] || { echo "ab_bench: $bin is not an executable" >&2; exit 1; }
done
run() { # binary, label, pair: one line per row set and behavior: pair label set,behavior mu hi su whole
  # (the bench's lines read "  recorded, CogFirst: model update  3.0 ...": the key is the
  # first two fields, the median the first number after the label)
  taskset -c "$cpu" "$1" control bench --cycles "$cycles" 2>/dev/null | awk -v l="$2" -v i="$3" '
    function median(  f) { for (f = 3; f <= NF; f++) if ($f ~ /^[0-9.]+$/) return $f }
    { k = $1 $2 }
    /: model update/ {mu[k] = median()} /: hierarchy  / {hi[k] = median()}
    /timed apart/ {su[k] = median()} /: whole cycle/ {wh[k] = median()}
    END {for (k in mu) print i, l, k, mu[k], hi[k], su[k], wh[k]}'
}
out=$(mktemp)
trap 'rm -f "$out"' EXIT
for i in $(seq 1 "$pairs"); do
  run "$a" A "$i" >>"$out" || { echo "ab_bench: $a control bench failed" >&2; exit 1; }
  run "$b" B "$i" >>"$out" || { echo "ab_bench: $b control bench failed" >&2; exit 1; }
  printf '\rab_bench: pair %d of %d' "$i" "$pairs" >&2
done
echo >&2
# The paired ratios, one column each, then the median and range of each column.
awk '{k = $1 " " $3} $2 == "A" {a[k] = $0} $2 == "B" {b[k] = $0}
  END {for (k in a) if (k in b) {
    split(a[k], x); split(b[k], y)
    printf "%.4f %.4f %.4f %.4f %.4f\n", y[5] / x[5], y[6] / x[6], y[4] / x[4], y[7] / x[7], (y[5] / y[4]) / (x[5] / x[4])
  }}' "$out" >"$out.r"
n=$(wc -l <"$out.r")
[ "$n" -gt 0 ] || { echo "ab_bench: no bench output (is $a a wbc binary?)" >&2; exit 1; }
echo "B/A over $n pairs (median [min..max]); B = $b, A = $a"
for c in 1 2 3 4 5; do
  name=$(echo "hierarchy supports model_update whole_cycle hierarchy/model_update" | cut -d' ' -f"$c")
  sort -g -k"$c","$c" "$out.r" | awk -v c="$c" -v n="$n" -v name="$name" '
    {v[NR] = $c} END {m = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
      printf "  %-24s %.3f [%.3f..%.3f]\n", name, m, v[1], v[n]}'
done
rm -f "$out.r"
