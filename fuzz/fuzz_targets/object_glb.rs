#![no_main]
// giraf::fuzz::TARGETS "object_glb"; what it reads is documented there.
#[global_allocator]
static ALLOCATOR: giraf::fuzz::LimitedAllocator = giraf::fuzz::LimitedAllocator;

libfuzzer_sys::fuzz_target!(|data: &[u8]| giraf::fuzz::run("object_glb", data));
