//! A small deterministic mutator for the test command's seeded run (`tests/fuzz_replay.rs`):
//! no coverage feedback (that is libFuzzer's job, `scripts/fuzz.sh`), but the mutations that
//! find decoder bugs fastest — bit flips, interesting integers over length and count fields,
//! truncation, duplicated and deleted ranges, splices of two seeds — repeatable from a seed.
use crate::rng::SplitMix64;

/// Integers that decoders mishandle: zero, one, sign and width boundaries.
const INTERESTING: &[u64] = &[
    0,
    1,
    2,
    3,
    7,
    8,
    16,
    64,
    127,
    128,
    255,
    256,
    4096,
    65535,
    65536,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x7fff_ffff_ffff_ffff,
    u64::MAX,
];

pub struct Mutator {
    rng: SplitMix64,
}

impl Mutator {
    pub fn new(seed: u64) -> Self {
        Self { rng: SplitMix64::new(seed) }
    }

    fn below(&mut self, n: usize) -> usize {
        self.rng.below(n.max(1) as u64) as usize
    }

    /// One to four mutations of `input`, with `other` as splice material.
    pub fn mutate(&mut self, input: &[u8], other: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        for _ in 0..1 + self.below(4) {
            self.mutate_once(&mut out, other);
        }
        out
    }

    fn mutate_once(&mut self, out: &mut Vec<u8>, other: &[u8]) {
        if out.is_empty() {
            out.extend_from_slice(&other[..other.len().min(64)]);
            return;
        }
        let len = out.len();
        match self.below(8) {
            0 => {
                let i = self.below(len);
                out[i] ^= 1 << self.below(8);
            }
            1 => {
                let i = self.below(len);
                out[i] = self.rng.next_u64() as u8;
            }
            2 => {
                // An interesting integer over 1, 2, 4 or 8 bytes, either byte order.
                let width = [1, 2, 4, 8][self.below(4)];
                if len >= width {
                    let i = self.below(len - width + 1);
                    let v = INTERESTING[self.below(INTERESTING.len())];
                    let bytes = if self.below(2) == 0 { v.to_le_bytes() } else { v.to_be_bytes() };
                    let src =
                        if self.below(2) == 0 { &bytes[..width] } else { &bytes[8 - width..] };
                    out[i..i + width].copy_from_slice(src);
                }
            }
            3 => out.truncate(self.below(len)),
            4 => {
                let a = self.below(len);
                let b = (a + 1 + self.below(64)).min(len);
                out.drain(a..b);
            }
            5 => {
                let a = self.below(len);
                let b = (a + 1 + self.below(64)).min(len);
                let chunk = out[a..b].to_vec();
                let at = self.below(len + 1);
                out.splice(at..at, chunk);
            }
            6 if !other.is_empty() => {
                let a = self.below(other.len());
                let b = (a + 1 + self.below(256)).min(other.len());
                let at = self.below(len + 1);
                let end = (at + (b - a)).min(len);
                out.splice(at..end, other[a..b].iter().copied());
            }
            _ => {
                // ASCII digits and JSON punctuation: text formats hide their lengths in digits.
                let i = self.below(len);
                out[i] = b"0123456789-.eE\"{}[],:nul"[self.below(24)];
            }
        }
    }
}
