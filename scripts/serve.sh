#!/usr/bin/env bash
# Build the wasm library and the page, then serve the demo on 127.0.0.1 and print its URL.
# Idempotent: installs only what is missing (wasm target, wasm-bindgen-cli, npm packages).
# PORT=8080 by default (the next free port is taken if it is busy).
# Open the URL in a browser with WebGPU (Chrome/Chromium 113+, or Firefox/Safari with WebGPU on).
. "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

giraf_step "rust target $GIRAF_WASM_TARGET" giraf_need_wasm_target
giraf_step "wasm-bindgen-cli" giraf_need_wasm_bindgen
giraf_step "npm packages (web/)" giraf_need_npm
giraf_step "wasm build (release) + wasm-bindgen" giraf_build_wasm
giraf_step "web build (vite)" giraf_build_web
giraf_print_timings
exec node "$GIRAF_ROOT/web/tests/static-server.mjs" "$GIRAF_ROOT/web/dist" --port "${PORT:-8080}"
