//! The project's random numbers: a seeded ChaCha8 stream turned into uniforms by this
//! module's own arithmetic, so a seed gives the same numbers on every platform and with
//! every version of `rand`. The training data, the weight initialisation and the sweeps'
//! per-run draws all come from here.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A uniform number in `[0, 1)` from the top 53 bits of the stream.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The generator of a seed.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
