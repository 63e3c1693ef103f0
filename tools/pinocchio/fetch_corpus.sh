#!/usr/bin/env bash
# The example-robot-data 6.0.0 corpus for controller/tests/corpus.rs: downloads the wheel
# from PyPI (pip, no install, no dependencies), checks its sha256 and extracts only the
# URDFs (each under its own licence, see the package's READMEs; not committed here) into
# target/corpus/robots. Idempotent: does nothing when they are there.
# usage: tools/pinocchio/fetch_corpus.sh [DEST=target/corpus]
set -euo pipefail
cd "$(dirname "$0")/../.."
DEST=${1:-target/corpus}
WHEEL=example_robot_data-6.0.0-0-py3-none-any.whl
SHA256=424092a8093411ac2cd4ccc0572382bfc6b5eb4833aa984ef5e671dd67cd0a6e
if [ -f "$DEST/robots/.complete" ]; then exit 0; fi
mkdir -p "$DEST"
if [ ! -f "$DEST/$WHEEL" ] || ! echo "$SHA256  $DEST/$WHEEL" | sha256sum -c --quiet - 2>/dev/null; then
  rm -f "$DEST/$WHEEL"
  python3 -m pip download --quiet --no-deps --only-binary=:all: \
    example-robot-data==6.0.0 -d "$DEST"
fi
echo "$SHA256  $DEST/$WHEEL" | sha256sum -c --quiet -
rm -rf "$DEST/robots"
python3 - "$DEST/$WHEEL" "$DEST/robots" <<'PY'
import sys, zipfile
from pathlib import Path
prefix = "cmeel.prefix/share/example-robot-data/robots/"
out = Path(sys.argv[2])
n = 0
with zipfile.ZipFile(sys.argv[1]) as z:
    for name in z.namelist():
        if name.startswith(prefix) and (name.endswith(".urdf") or name.endswith("README.md")):
            dest = out / name[len(prefix):]
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(z.read(name))
            n += name.endswith(".urdf")
(out / ".complete").write_text(f"{n}\n")
print(f"example-robot-data 6.0.0: {n} URDFs in {out}")
PY
rm -f "$DEST/$WHEEL"
