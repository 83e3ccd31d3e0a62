#!/usr/bin/env bash
# Re-vendor three.js into gceval/report/vendor/three/ (the leaderboard page's 3D viewer, embedded so that the page
# works offline): the npm package three@VERSION fetched with `npm pack` (the npm registry), its minified module, the
# GLTFLoader, OrbitControls and BufferGeometryUtils (which GLTFLoader imports) copied unchanged with the LICENSE, and
# SOURCES.json recording the version, the tarball's integrity and each file's sha256.
#
#   scripts/vendor_three.sh [VERSION]      (default: the version in SOURCES.json)
set -euo pipefail
cd "$(dirname "$0")/.."
DEST=gceval/report/vendor/three
VERSION="${1:-$(python3 -c "import json;print(json.load(open('$DEST/SOURCES.json'))['version'])" 2>/dev/null || echo 0.170.0)}"
BUILD="$(mktemp -d)"
trap 'rm -rf "$BUILD"' EXIT
(cd "$BUILD" && npm pack "three@$VERSION" --silent >/dev/null && tar xzf "three-$VERSION.tgz")
INTEGRITY="$(cd "$BUILD" && npm view "three@$VERSION" dist.integrity)"
mkdir -p "$DEST"
P="$BUILD/package"
cp "$P/LICENSE" "$DEST/LICENSE"
cp "$P/build/three.module.min.js" "$DEST/three.module.min.js"
cp "$P/examples/jsm/loaders/GLTFLoader.js" "$DEST/GLTFLoader.js"
cp "$P/examples/jsm/controls/OrbitControls.js" "$DEST/OrbitControls.js"
cp "$P/examples/jsm/utils/BufferGeometryUtils.js" "$DEST/BufferGeometryUtils.js"
python3 - "$DEST" "$VERSION" "$INTEGRITY" <<'PY'
import hashlib, json, sys
from pathlib import Path
dest, version, integrity = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
files = {"three.module.min.js": "build/three.module.min.js", "GLTFLoader.js": "examples/jsm/loaders/GLTFLoader.js",
         "OrbitControls.js": "examples/jsm/controls/OrbitControls.js",
         "BufferGeometryUtils.js": "examples/jsm/utils/BufferGeometryUtils.js", "LICENSE": "LICENSE"}
doc = {"package": "three", "version": version, "registry": "npm", "tarball_integrity": integrity, "license": "MIT",
       "files": {k: {"from": v, "sha256": hashlib.sha256((dest / k).read_bytes()).hexdigest()} for k, v in files.items()}}
(dest / "SOURCES.json").write_text(json.dumps(doc, indent=1) + "\n")
PY
echo "three $VERSION -> $DEST"
