#!/usr/bin/env bash
# Regenerates the corpus table of docs/corpus.md: runs the corpus test (which fetches the
# URDFs on first use, see fetch_corpus.sh) and puts the table it writes
# (target/corpus/table.md) between the markers of docs/corpus.md.
# usage: tools/pinocchio/corpus_table.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo test -p controller --release --test corpus -- --exact example_robot_data_corpus_matches_pinocchio >/dev/null
python3 - docs/corpus.md target/corpus/table.md <<'PY'
import sys
doc, table = sys.argv[1], open(sys.argv[2]).read().strip()
begin, end = "<!-- corpus table: begin -->", "<!-- corpus table: end -->"
text = open(doc).read()
head, rest = text.split(begin, 1)
_, tail = rest.split(end, 1)
open(doc, "w").write(f"{head}{begin}\n{table}\n{end}{tail}")
rows = sum(1 for l in table.splitlines() if l.startswith("| ")) - 2  # less the header and the rule
print(f"{doc}: the corpus table, {rows} rows")
PY
