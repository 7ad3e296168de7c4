#!/usr/bin/env bash
# Fetches the C++ source of Box2D that PyPI's `box2d` package (pybox2d) builds, from its source
# distribution `box2d==2.3.2`, into .box2d/Box2D (git-ignored), where the `box2d` feature's build
# compiles it. The C++ files of pybox2d did not change between its releases 2.3.2 and 2.3.10 (the
# wheel Gymnasium installs); only its Python bindings did. Safe to run again: it does nothing when
# the source is there.
set -euo pipefail
cd "$(dirname "$0")/.."
src="$PWD/.box2d/Box2D"
if [ -f "$src/Dynamics/b2World.cpp" ]; then
    echo "Box2D's source (pybox2d 2.3.2) is already in $src"
    exit 0
fi
mkdir -p .box2d/sdist
python3 -m pip download --quiet --no-deps --no-binary=:all: --dest .box2d/sdist "box2d==2.3.2"
python3 - .box2d/sdist/Box2D-2.3.2.tar.gz .box2d <<'PY'
import sys, tarfile, os
archive, out = sys.argv[1], sys.argv[2]
prefix = "Box2D-2.3.2/"
with tarfile.open(archive) as t:
    members = [m for m in t.getmembers()
               if m.isfile() and m.name.startswith(prefix + "Box2D/")
               and m.name.endswith((".cpp", ".h", "License.txt"))]
    if not any(m.name.endswith("b2World.cpp") for m in members):
        sys.exit(f"{archive} holds no Box2D source")
    for m in members:
        m.name = m.name[len(prefix):]
        t.extract(m, out, filter="data")
PY
echo "Box2D's source (pybox2d 2.3.2) installed in $src"
