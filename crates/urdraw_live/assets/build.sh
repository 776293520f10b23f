#!/usr/bin/env bash
# Builds live.html, the live view's one self-contained page: src/live.js bundled with three.js
# (MIT, THREE-LICENSE) by esbuild, minified, inlined into src/page.html. The versions are pinned
# in package.json / package-lock.json; run from anywhere:  crates/urdraw_live/assets/build.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp "$here/package.json" "$here/package-lock.json" "$work/"
(cd "$work" && npm ci --silent --no-audit --no-fund)
cp "$here/src/live.js" "$work/"
"$work/node_modules/.bin/esbuild" "$work/live.js" --bundle --minify --format=iife \
  --target=es2020 --legal-comments=none --outfile="$work/live.min.js"
node -e '
  const fs = require("fs");
  const [page, js, out] = process.argv.slice(1);
  const html = fs.readFileSync(page, "utf8");
  const script = fs.readFileSync(js, "utf8").replace(/<\/script/gi, "<\\/script");
  fs.writeFileSync(out, html.replace("/*SCRIPT*/", () => script));
' "$here/src/page.html" "$work/live.min.js" "$here/live.html"
cp "$work/node_modules/three/LICENSE" "$here/THREE-LICENSE"
ls -l "$here/live.html"
