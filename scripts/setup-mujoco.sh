#!/usr/bin/env bash
# Installs the MuJoCo 3.17.0 C library and headers for the `synergait-sim` crate (mujoco-rs 7.0.0
# links it dynamically).
#
# Source: the official PyPI wheel `mujoco==3.17.0`, fetched with pip (the only channel this project
# uses), checked against the sha256 below, then unpacked into the git-ignored folder
#
#   third_party/mujoco/include/mujoco/*.h
#   third_party/mujoco/lib/libmujoco.so.3.17.0
#   third_party/mujoco/lib/libmujoco.so -> libmujoco.so.3.17.0
#
# `.cargo/config.toml` points MUJOCO_DYNAMIC_LINK_DIR at third_party/mujoco/lib, and sim/build.rs
# makes the library findable at run time, so no LD_LIBRARY_PATH is needed afterwards.
#
# Needs: Linux (x86_64 or aarch64), python3 with pip, network access to PyPI.
# Idempotent: if the library is already installed and its checksum is right, it does nothing.
#
# Environment:
#   PYTHON=...        interpreter to run pip with (default: python3)
#   MUJOCO_WHEEL=...  use this already-downloaded wheel instead of downloading (still verified)
#   FORCE=1           reinstall even if a valid install is present
set -euo pipefail

MUJOCO_VERSION="3.17.0"
# The wheel is pinned to one Python tag (cp311) whatever the local Python is, so that the file and
# its checksum are the same on every machine; only the C library and headers are used from it.
PY_TAG="cp311"

die() { echo "setup-mujoco: error: $*" >&2; exit 1; }
info() { echo "setup-mujoco: $*"; }

[ "$(uname -s)" = "Linux" ] || die "only Linux is supported (this is $(uname -s))."
case "$(uname -m)" in
  x86_64)
    PLATFORM="manylinux_2_28_x86_64"
    WHEEL_NAME="mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl"
    WHEEL_SHA256="d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874"
    LIB_SHA256="23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad"
    ;;
  aarch64|arm64)
    PLATFORM="manylinux_2_28_aarch64"
    WHEEL_NAME="mujoco-3.17.0-cp311-cp311-manylinux_2_27_aarch64.manylinux_2_28_aarch64.whl"
    WHEEL_SHA256="91a70ed9979c383ff1f5c03f25cc2e1280a8254c1a8e558d5dd7f4184f01efc9"
    LIB_SHA256="e2edd0204fb9229f75f332a4fcd1a32345bb9f90651dc0fddfa20ec0670db789"
    ;;
  *) die "unsupported CPU architecture '$(uname -m)' (supported: x86_64, aarch64)." ;;
esac

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEST="$ROOT/third_party/mujoco"
LIB="libmujoco.so.$MUJOCO_VERSION"
PYTHON="${PYTHON:-python3}"

command -v "$PYTHON" >/dev/null 2>&1 || die "'$PYTHON' not found: install Python 3 with pip (or set PYTHON=/path/to/python3)."

sha256_of() {
  "$PYTHON" - "$1" <<'PY'
import hashlib, sys
h = hashlib.sha256()
with open(sys.argv[1], "rb") as f:
    for chunk in iter(lambda: f.read(1 << 20), b""):
        h.update(chunk)
print(h.hexdigest())
PY
}

installed_ok() {
  [ -f "$DEST/lib/$LIB" ] || return 1
  [ "$(readlink "$DEST/lib/libmujoco.so" 2>/dev/null || true)" = "$LIB" ] || return 1
  [ -f "$DEST/include/mujoco/mujoco.h" ] || return 1
  [ "$(sha256_of "$DEST/lib/$LIB")" = "$LIB_SHA256" ] || return 1
}

if [ "${FORCE:-0}" != "1" ] && installed_ok; then
  info "MuJoCo $MUJOCO_VERSION already installed in $DEST (checksum ok); nothing to do."
  exit 0
fi

TMP="$(mktemp -d "${TMPDIR:-/tmp}/setup-mujoco.XXXXXX")"
trap 'rm -rf "$TMP"' EXIT

if [ -n "${MUJOCO_WHEEL:-}" ]; then
  [ -f "$MUJOCO_WHEEL" ] || die "MUJOCO_WHEEL='$MUJOCO_WHEEL' is not a file."
  WHEEL="$MUJOCO_WHEEL"
  info "using the wheel $WHEEL"
else
  "$PYTHON" -m pip --version >/dev/null 2>&1 \
    || die "pip is not available for '$PYTHON': install it (e.g. 'apt-get install python3-pip' or '$PYTHON -m ensurepip')."
  info "downloading mujoco==$MUJOCO_VERSION ($PLATFORM, $PY_TAG) from PyPI with pip ..."
  if ! "$PYTHON" -m pip download "mujoco==$MUJOCO_VERSION" --no-deps --only-binary=:all: \
        --platform "$PLATFORM" --python-version 3.11 --implementation cp --abi "$PY_TAG" \
        --disable-pip-version-check --quiet -d "$TMP/dl"; then
    die "pip could not download mujoco==$MUJOCO_VERSION (network or PyPI problem?). See pip's message above."
  fi
  WHEEL="$TMP/dl/$WHEEL_NAME"
  [ -f "$WHEEL" ] || die "pip did not produce the expected wheel $WHEEL_NAME (got: $(ls "$TMP/dl" 2>/dev/null | tr '\n' ' '))."
fi

GOT="$(sha256_of "$WHEEL")"
[ "$GOT" = "$WHEEL_SHA256" ] || die "checksum mismatch for $(basename "$WHEEL"):
  expected sha256 $WHEEL_SHA256
  got      sha256 $GOT
Refusing to install. Delete the file and retry; if it persists, PyPI serves a different file than the one pinned here."

info "checksum ok; unpacking headers and $LIB ..."
STAGE="$TMP/stage"
"$PYTHON" - "$WHEEL" "$STAGE" "$LIB" <<'PY'
import os, shutil, sys, zipfile
wheel, stage, lib = sys.argv[1:4]
os.makedirs(os.path.join(stage, "lib"))
n_headers = 0
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        name = info.filename
        if info.is_dir():
            continue
        if name.startswith("mujoco/include/"):
            rel = name[len("mujoco/"):]
            if ".." in rel.split("/"):
                sys.exit(f"unsafe path in wheel: {name}")
            out = os.path.join(stage, rel)
        elif name == f"mujoco/{lib}":
            out = os.path.join(stage, "lib", lib)
        else:
            continue
        os.makedirs(os.path.dirname(out), exist_ok=True)
        with z.open(info) as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst)
        if out.endswith(".h"):
            n_headers += 1
if not os.path.isfile(os.path.join(stage, "lib", lib)):
    sys.exit(f"{lib} not found in the wheel")
if not os.path.isfile(os.path.join(stage, "include", "mujoco", "mujoco.h")):
    sys.exit("include/mujoco/mujoco.h not found in the wheel")
print(f"setup-mujoco: unpacked {n_headers} headers")
PY
chmod 755 "$STAGE/lib/$LIB"
ln -s "$LIB" "$STAGE/lib/libmujoco.so"
[ "$(sha256_of "$STAGE/lib/$LIB")" = "$LIB_SHA256" ] || die "unpacked $LIB has an unexpected checksum."
echo "$MUJOCO_VERSION $WHEEL_SHA256" > "$STAGE/VERSION"

mkdir -p "$ROOT/third_party"
rm -rf "$DEST"
mv "$STAGE" "$DEST"
installed_ok || die "installation in $DEST failed verification."
info "installed MuJoCo $MUJOCO_VERSION in $DEST"
info "build with cargo as usual (MUJOCO_DYNAMIC_LINK_DIR is set in .cargo/config.toml)."
