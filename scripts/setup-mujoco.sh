#!/usr/bin/env bash
# Fetch MuJoCo 3.17.0 (library + headers) and dm_control's cheetah / walker model files from their
# PyPI wheels, without any of their Python dependencies, into a cache directory outside the source
# tree. Nothing from the wheels is committed. Needs python3 with pip.
#
#   scripts/setup-mujoco.sh            # installs into ${MMRL_MUJOCO_DIR:-$HOME/.cache/mmrl/mujoco-3.17.0}
#   eval "$(scripts/setup-mujoco.sh --env)"   # the same, then exports the variables a build needs
#
# Layout it leaves:
#   $DIR/lib/libmujoco.so.3.17.0, $DIR/lib/libmujoco.so -> libmujoco.so.3.17.0
#   $DIR/include/mujoco/*.h
#   $DIR/models/suite/{cheetah,walker}.xml and $DIR/models/suite/common/*.xml
# The directory appears complete or not at all (built in a temporary sibling, then renamed).
set -euo pipefail

MUJOCO_VERSION=3.17.0
DM_CONTROL_VERSION=1.0.52
DIR="${MMRL_MUJOCO_DIR:-$HOME/.cache/mmrl/mujoco-$MUJOCO_VERSION}"
PRINT_ENV=0
for arg in "$@"; do
  case "$arg" in
    --env) PRINT_ENV=1 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "setup-mujoco.sh: unknown argument '$arg' (allowed: --env, --help)" >&2; exit 2 ;;
  esac
done

say() { echo "setup-mujoco: $*" >&2; }

if [ -f "$DIR/lib/libmujoco.so" ] && [ -f "$DIR/models/suite/cheetah.xml" ] && [ -f "$DIR/models/suite/walker.xml" ]; then
  say "already installed in $DIR"
else
  command -v python3 >/dev/null || { say "python3 with pip is needed to fetch the wheels"; exit 1; }
  mkdir -p "$(dirname "$DIR")"
  WORK="$(mktemp -d "$DIR.partial.XXXXXX")"
  trap 'rm -rf "$WORK"' EXIT
  say "downloading mujoco==$MUJOCO_VERSION and dm_control==$DM_CONTROL_VERSION wheels (no dependencies)"
  # The library inside is the same for every CPython tag; pin one so any local python works.
  python3 -m pip download --quiet --no-deps --only-binary=:all: \
    --python-version 3.11 --platform manylinux_2_28_x86_64 \
    --dest "$WORK/wheels" "mujoco==$MUJOCO_VERSION" "dm_control==$DM_CONTROL_VERSION"
  # Unpack only what is needed (python's zipfile, so no unzip binary is required).
  extract() { # WHEEL DEST PATTERN...
    python3 - "$@" <<'PY'
import fnmatch, sys, zipfile
wheel, dest, patterns = sys.argv[1], sys.argv[2], sys.argv[3:]
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist() if any(fnmatch.fnmatch(n, p) for p in patterns)]
    missing = [p for p in patterns if not any(fnmatch.fnmatch(n, p) for n in names)]
    if missing:
        sys.exit(f"setup-mujoco: {wheel} has no {missing}")
    for n in names:
        z.extract(n, dest)
PY
  }
  extract "$(ls "$WORK"/wheels/mujoco-*.whl)" "$WORK/mujoco-wheel" "mujoco/libmujoco.so.$MUJOCO_VERSION" "mujoco/include/*"
  extract "$(ls "$WORK"/wheels/dm_control-*.whl)" "$WORK/dm-wheel" \
    "dm_control/suite/cheetah.xml" "dm_control/suite/walker.xml" "dm_control/suite/common/*.xml"
  STAGE="$WORK/stage"
  mkdir -p "$STAGE/lib" "$STAGE/models"
  mv "$WORK/mujoco-wheel/mujoco/libmujoco.so.$MUJOCO_VERSION" "$STAGE/lib/"
  ln -s "libmujoco.so.$MUJOCO_VERSION" "$STAGE/lib/libmujoco.so"
  mv "$WORK/mujoco-wheel/mujoco/include" "$STAGE/include"
  mv "$WORK/dm-wheel/dm_control/suite" "$STAGE/models/suite"
  rm -rf "$DIR"
  mv "$STAGE" "$DIR"
  say "installed into $DIR"
fi

if [ "$PRINT_ENV" = 1 ]; then
  echo "export MUJOCO_DYNAMIC_LINK_DIR='$DIR/lib'"
  echo "export MMRL_MUJOCO_DIR='$DIR'"
else
  say "build with:  MUJOCO_DYNAMIC_LINK_DIR='$DIR/lib' cargo build --release --features mujoco"
fi
