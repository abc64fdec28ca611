#!/usr/bin/env bash
# Run the whole test suite: rustfmt, native cargo tests, clippy, the release wasm build, the page build, then the
# node tests (Khronos glTF validator on the assets, the page in headless Chromium over WebGPU).
# Idempotent: installs only what is missing (Debian chromium + mesa-vulkan-drivers, wasm target,
# wasm-bindgen-cli, npm packages, the anny wheel). Exits non-zero on the first failure.
# Screenshots from the browser test go to artifacts/.
. "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
cd "$GIRAF_ROOT"

giraf_require native_tests
giraf_require browser_tests
# The Rust tests read the wheels where this run keeps them (GIRAF_CACHE may point elsewhere).
export GIRAF_MINILM_WHEEL="$GIRAF_MINILM_WHEEL"
# The body-conversion test must not skip for want of the wheel (crates/giraf-core/src/body/tests.rs).
export GIRAF_REQUIRE_WHEEL=1
# Nor the Blender export test for want of Blender (tests/export_tools.rs).
export GIRAF_REQUIRE_BLENDER=1
# The Python reader's venv (scripts/giraf_read.py, tests/export_tools.rs).
export GIRAF_READ_PYTHON="$GIRAF_READ_PYTHON"
# Mesa's Vulkan WSI complains on every instance without a runtime dir; give it a private one.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR=$(mktemp -d) && export XDG_RUNTIME_DIR
fi
if [ "${CI:-}" = true ]; then
    # A clean clone shares no build cache: drop full debug info and incremental state, which
    # only slow a cold build down (same opt-levels and debug assertions as a local `cargo test`).
    export CARGO_PROFILE_DEV_DEBUG=line-tables-only CARGO_INCREMENTAL=0
fi
giraf_step "rustfmt (rustfmt.toml)" cargo fmt --check
# The layers (docs/ARCHITECTURE.md) hold: no imports in a circle between folders or files.
giraf_step "import cycles (folders)" python3 scripts/import_cycles.py 1
giraf_step "import cycles (files)" python3 scripts/import_cycles.py 2
giraf_step "cargo test (native, all targets)" cargo test --all-targets
giraf_step "cargo test --doc" cargo test --doc
giraf_step "clippy (native, all targets, warnings are errors)" cargo clippy --all-targets -- -D warnings
# crates/giraf-core/src/web and the browser-only paths compile for wasm32 only: lint them there too.
giraf_step "clippy (wasm32 library, warnings are errors)" cargo clippy --target wasm32-unknown-unknown -p giraf-core --lib -- -D warnings
# The web build builds the wasm first (GIRAF_NEEDS[web] in setup.sh).
giraf_step "web build (vite)" giraf_build_web
giraf_print_timings
echo "==> node tests (glTF validator, headless Chromium + WebGPU)" >&2
mkdir -p artifacts
exec node --test --test-concurrency=1 web/tests/setup.test.mjs web/tests/gltf.test.mjs web/tests/size.test.mjs web/tests/browser.test.mjs web/tests/animation.test.mjs web/tests/model.test.mjs web/tests/demo.test.mjs web/tests/fallback.test.mjs web/tests/subpath.test.mjs web/tests/concurrency.test.mjs web/tests/worker.test.mjs web/tests/warmup.test.mjs web/tests/export.test.mjs web/tests/teach.test.mjs web/tests/phone.test.mjs web/tests/engines.test.mjs web/tests/start.test.mjs
