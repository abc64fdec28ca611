#!/usr/bin/env bash
# A training run's behaviour in two minutes (issue #33): the acceptance prompts (seed 0, the
# shipped faint stencil) and the path check — four sentences in one scene, which differ only in
# where the person should go — with the root paths of both (scripts/root_paths.py); then, when
# the run names its corpus (run.json) or DATA is given, whether it reads the text at the start
# of task clips and scene walks (`giraf eval text-gap`, step 950).
#
#   scripts/check_run.sh RUN_DIR OUT [GIRAF] [DATA]   e.g. scripts/check_run.sh /work/runs/stage16 /tmp/s16
#
# RUN_DIR is a run directory or bundle (config.json, stats.json, denoiser.bpk); OUT gets
# OUT/bundle, OUT/acceptance (samples + success.json) and OUT/paths (the path check).
set -euo pipefail
cd "$(dirname "$0")/.."
run=$1; out=$2; G=${3:-target/release/giraf}; data=${4:-}
if [ -z "$data" ] && [ -f "$run/run.json" ]; then
  data=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("data", ""))' "$run/run.json")
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
rm -rf "$out"; mkdir -p "$out/bundle" "$out/paths"
cp "$run/config.json" "$run/stats.json" "$run/denoiser.bpk" "$out/bundle/"
cp assets/model/start_pose.json "$out/bundle/"
python3 - "$out/bundle/config.json" <<'PY'
import json, sys
p = sys.argv[1]; c = json.load(open(p)); c["denoiser"]["output_smoothing"] = "faint_binomial3"
json.dump(c, open(p, "w"), indent=1)
PY
nice "$G" eval success --model "$out/bundle" --out "$out/acceptance" --seed 0 2>&1 | grep "^success" | cut -c1-60
python3 scripts/root_paths.py "$out/acceptance"
for obj in drawer refrigerator; do
  for p in "open the $obj with your right hand" "walk past the $obj" "walk up to the $obj and stop" "turn around and walk away from the $obj"; do
    nice "$G" sample --model "$out/bundle" --prompt "$p" --object $obj --distance 1.5 --seed 0 --windows 2 \
      --out "$out/paths/$(echo "$p" | tr ' ' _).glb" > /dev/null
  done
done
echo "path check (object at the origin, the person 1.85 m out facing it):"
python3 scripts/root_paths.py "$out/paths"
if [ -n "$data" ] && [ -f "$data/manifest.json" ]; then
  echo "text gap on $data (loss with own / another / the null sentence):"
  nice "$G" eval text-gap --model "$out/bundle" --data "$data" --out "$out/text_gap.json" 2>&1 \
    | grep -E "^windows|(clipstart|scenestart) +950"
fi
