#!/usr/bin/env bash
# Fetches MuJoCo 3.17.0's shared library from PyPI's `mujoco==3.17.0` wheel into .mujoco/lib
# (git-ignored), where the build (MUJOCO_DYNAMIC_LINK_DIR, set in .cargo/config.toml) and the
# binaries built here (their run path, relative to themselves) find it. Safe to run again: it
# does nothing when the library is there.
#
#   bash scripts/setup-mujoco.sh --install PREFIX
#
# also copies the library to PREFIX/lib/iterdiayn-gpu, where a binary in PREFIX/bin finds it
# (after `cargo install --path . --features mujoco --root PREFIX`, or a copy of the binary into
# PREFIX/bin; ~/.local and ~/.cargo are the usual PREFIX). A binary also finds the library in its
# own folder.
set -euo pipefail
cd "$(dirname "$0")/.."
lib="$PWD/.mujoco/lib"
install_into=""
if [ "${1:-}" = "--install" ]; then
    install_into="${2:?usage: $0 --install PREFIX}/lib/iterdiayn-gpu"
fi
install() {
    if [ -n "$install_into" ]; then
        mkdir -p "$install_into"
        cp "$lib/libmujoco.so.3.17.0" "$install_into/"
        echo "MuJoCo 3.17.0 copied to $install_into"
    fi
}
if [ -e "$lib/libmujoco.so.3.17.0" ] && [ -L "$lib/libmujoco.so" ]; then
    echo "MuJoCo 3.17.0 is already in $lib"
    install
    exit 0
fi
mkdir -p "$lib" .mujoco/wheel
python3 -m pip download --quiet --no-deps --only-binary=:all: --dest .mujoco/wheel "mujoco==3.17.0"
wheel=$(ls .mujoco/wheel/mujoco-3.17.0-*.whl | head -n 1)
python3 - "$wheel" "$lib" <<'PY'
import sys, zipfile, shutil, os
wheel, lib = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist() if n.endswith("libmujoco.so.3.17.0")]
    if not names:
        sys.exit(f"{wheel} holds no libmujoco.so.3.17.0")
    with z.open(names[0]) as src, open(os.path.join(lib, "libmujoco.so.3.17.0"), "wb") as dst:
        shutil.copyfileobj(src, dst)
PY
ln -sf libmujoco.so.3.17.0 "$lib/libmujoco.so"
echo "MuJoCo 3.17.0 installed in $lib"
install
