#!/usr/bin/env bash
# Regenerate the native references the browser tests compare the page against, for the weights
# in assets/model: tests/fixtures/sample_reference.json (a 4-step DDIM sample's rows) and
# tests/fixtures/dno_web_reference.json (a 4-iteration DNO's losses). Run after shipping new
# weights; each request is read from the fixture itself, so only the numbers change.
set -euo pipefail
cd "$(dirname "$0")/.."
GIRAF="${GIRAF:-target/release/giraf}"
[ -x "$GIRAF" ] || cargo build --release --bin giraf
export GIRAF_MINILM_WHEEL="${GIRAF_MINILM_WHEEL:-$(ls "$PWD"/.cache/wheels/gt_all*.whl | head -1)}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

python3 - "$tmp" <<'EOF'
import json, sys
tmp = sys.argv[1]
for name in ["sample_reference", "dno_web_reference"]:
    json.dump(json.load(open(f"tests/fixtures/{name}.json"))["request"], open(f"{tmp}/{name}.request.json", "w"))
EOF

"$GIRAF" sample --request "$tmp/sample_reference.request.json" --out "$tmp/ref.glb" --rows-out tests/fixtures/sample_reference.json
"$GIRAF" sample --request "$tmp/dno_web_reference.request.json" --out "$tmp/web.glb"

python3 - "$tmp" <<'EOF'
import json, sys
tmp = sys.argv[1]
path = "tests/fixtures/dno_web_reference.json"
ref = json.load(open(path))
motion = json.load(open(f"{tmp}/web.json"))
ref["request"] = motion["request"]
ref["iterations"] = motion["dno"]["iterations"]
json.dump(ref, open(path, "w"), indent=1)
print(f"wrote {path}: {len(ref['iterations'])} DNO iterations")
EOF
