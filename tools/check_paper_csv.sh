#!/bin/sh
# Are the paper scenario's CSVs (eq29.csv, eq31.csv of `wbc scenario paper-sec5`, all columns
# but the timing compute_us) bit-identical to docs/paper_sec5.sha256? `--update` writes that
# file instead: run it before a refactor, the check after. Uses $WBC, else builds wbc.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
hashes="$root/docs/paper_sec5.sha256"
case "${1:-}" in
    ""|--update) ;;
    *) echo "usage: $0 [--update]" >&2; exit 2 ;;
esac
if [ -z "${WBC:-}" ]; then
    (cd "$root" && cargo build --release --quiet --bin wbc)
    WBC="${CARGO_TARGET_DIR:-$root/target}/release/wbc"
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if ! "$WBC" scenario paper-sec5 --out "$out/run" >/dev/null 2>"$out/err"; then
    cat "$out/err" >&2
    exit 1
fi
# compute_us is the wall-clock time of a step: not part of the comparison.
for f in eq29.csv eq31.csv; do
    awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "compute_us") c = i }
        { s = ""; sep = ""; for (i = 1; i <= NF; i++) if (i != c) { s = s sep $i; sep = "," }
          print s }' "$out/run/$f" >"$out/$f"
done
(cd "$out" && sha256sum eq29.csv eq31.csv) >"$out/now.sha256"
if [ "${1:-}" = --update ]; then
    cp "$out/now.sha256" "$hashes"
    echo "wrote $hashes"
elif cmp -s "$out/now.sha256" "$hashes"; then
    echo "paper-sec5: eq29.csv and eq31.csv are bit-identical to $hashes"
else
    echo "paper-sec5: the CSVs differ from $hashes:"
    diff "$hashes" "$out/now.sha256" || true
    exit 1
fi
