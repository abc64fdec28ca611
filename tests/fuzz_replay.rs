//! The test command's short seeded run of every fuzz target (`giraf::fuzz::TARGETS`): each
//! target's seeds, every regression input the coverage-guided fuzzer ever found
//! (`fuzz/regressions/<target>/`), then a few hundred deterministic mutations of the seeds.
//! The long, coverage-guided runs are `scripts/fuzz.sh` (nightly, libFuzzer); this run keeps
//! every bug they found fixed and catches new panics on stable, on every commit.
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use giraf::fuzz::{repo_seeds, Mutator, Target, TARGETS};

/// A single allocation over 1 GiB aborts the run (libFuzzer's malloc limit, without a sanitizer).
#[global_allocator]
static ALLOCATOR: giraf::fuzz::LimitedAllocator = giraf::fuzz::LimitedAllocator;

/// Mutations per target, and the wall-time cap on them (debug builds are slow on big seeds).
const MUTATIONS: usize = 3000;
const MUTATION_BUDGET: Duration = Duration::from_secs(5);
/// No single input may take this long, even in a debug build (libFuzzer's limit is 1 s, release).
const SLOW_INPUT: Duration = Duration::from_secs(10);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn files_in(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.path().is_file())
                .map(|e| (e.path().display().to_string(), std::fs::read(e.path()).unwrap()))
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

fn seeds(t: &Target) -> Vec<(String, Vec<u8>)> {
    let mut out = files_in(&repo().join("fuzz/seeds").join(t.name));
    for (_, path) in repo_seeds().iter().filter(|(n, _)| *n == t.name) {
        out.push((path.to_string(), std::fs::read(repo().join(path)).unwrap()));
    }
    out
}

/// Runs `data` through the target; a panic fails the test with the input saved for replay.
fn check(t: &Target, what: &str, data: &[u8]) {
    let started = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| (t.run)(data)));
    let took = started.elapsed();
    let save = || {
        let dir = repo().join("target/fuzz-replay-failures").join(t.name);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{:016x}", fnv(data)));
        std::fs::write(&path, data).unwrap();
        path
    };
    if outcome.is_err() {
        panic!(
            "fuzz target {} panicked on {what}; the input is {} (add it to fuzz/regressions/{}/ once fixed)",
            t.name,
            save().display(),
            t.name
        );
    }
    assert!(
        took < SLOW_INPUT,
        "fuzz target {} took {took:?} on {what} (input saved as {})",
        t.name,
        save().display()
    );
}

fn fnv(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

fn replay(name: &str) {
    let t = giraf::fuzz::target(name).unwrap();
    let seeds = seeds(t);
    assert!(!seeds.is_empty(), "fuzz target {name} has no seeds");
    for (what, data) in &seeds {
        check(t, what, data);
    }
    let regressions = files_in(&repo().join("fuzz/regressions").join(name));
    for (what, data) in &regressions {
        check(t, what, data);
    }
    let mut m = Mutator::new(0x6172_6166 ^ fnv(name.as_bytes()));
    let started = Instant::now();
    let mut n = 0;
    while n < MUTATIONS && started.elapsed() < MUTATION_BUDGET {
        let (_, base) = &seeds[n % seeds.len()];
        let (_, other) = &seeds[(n / seeds.len() + 1) % seeds.len()];
        let input = m.mutate(base, other);
        check(t, &format!("mutation {n}"), &input);
        n += 1;
    }
    eprintln!(
        "{name}: {} seeds, {} regressions, {n} mutations in {:.1} s",
        seeds.len(),
        regressions.len(),
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn every_target_is_replayed_here() {
    for t in TARGETS {
        assert!(REPLAYED.contains(&t.name), "add {} to replay_tests! below", t.name);
        assert!(
            repo().join("fuzz/fuzz_targets").join(format!("{}.rs", t.name)).is_file(),
            "fuzz/fuzz_targets/{}.rs is missing",
            t.name
        );
    }
}

macro_rules! replay_tests {
    ($($name:ident),* $(,)?) => {
        const REPLAYED: &[&str] = &[$(stringify!($name)),*];
        $( #[test] fn $name() { replay(stringify!($name)); } )*
    };
}

replay_tests!(
    object_glb,
    body_glb,
    smplx_npz,
    parahome_sequence,
    burnpack_weights,
    safetensors_text,
    tokenizer_json,
    config_json,
    corpus,
    motion_json,
    share_link,
);
