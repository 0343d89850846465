#!/usr/bin/env bash
# Rebuild the viewer bundle from web/ with the pinned lockfile (npm ci) in a scratch copy and
# compare it byte for byte with the committed src/drivable/web/viewer.js.
#   web/rebuild-check.sh            check (exit 1 on a difference)
#   web/rebuild-check.sh --record   rewrite web/bundle.sha256 after a deliberate rebuild
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
# the same layout as the repository, so that package.json's own build script runs as it is
mkdir -p "$scratch/web" "$scratch/src/drivable/web"
cp "$here/package.json" "$here/package-lock.json" "$scratch/web/"
cp -r "$here/src" "$scratch/web/src"
(cd "$scratch/web" && npm ci --no-audit --no-fund --loglevel=error >/dev/null \
    && npm run --silent build >/dev/null 2>&1)
if [ "${1:-}" = "--record" ]; then
    (cd "$root" && sha256sum web/package.json web/package-lock.json web/src/viewer.js \
        src/drivable/web/viewer.js > web/bundle.sha256)
    echo "recorded web/bundle.sha256"
fi
if cmp -s "$scratch/src/drivable/web/viewer.js" "$root/src/drivable/web/viewer.js"; then
    echo "viewer bundle: rebuilt from web/ and identical to src/drivable/web/viewer.js"
else
    echo "viewer bundle: rebuilt from web/ but differs from src/drivable/web/viewer.js" >&2
    exit 1
fi
