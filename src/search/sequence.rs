//! Candidates from their index: a scrambled Sobol sequence mapped into the bounds.
//! WGSL twin: `shaders/shared/sequence.wgsl` (integer arithmetic only, so both sides produce
//! bit-identical unit coordinates).
//!
//! The parameters fall into three groups that the model uses apart: the index (n - 1, kappa)
//! enters only Q, the shape (s, q) only D, the scale (rho_d, rho_s) only the final sum. A
//! candidate is a triple (index sample j, shape sample m, scale sample l), each a point of its
//! own 2-D (or 1-D, when a parameter is fixed) Owen-scrambled Sobol sequence, so the expensive
//! parts (Q, D) are formed once per sample and point and shared by every candidate that uses
//! them (see `search::plan`).

/// Index of each group.
pub const GROUP_SCALE: usize = 0;
pub const GROUP_SHAPE: usize = 1;
pub const GROUP_INDEX: usize = 2;

/// A 32-bit integer hash (lowbias32, Chris Wellons). WGSL: `hash_u32`.
pub fn hash_u32(x: u32) -> u32 {
    let mut x = x;
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Laine-Karras style permutation of the bits above each bit (Burley 2020). WGSL: `lk_permute`.
pub fn lk_permute(x: u32, seed: u32) -> u32 {
    let mut x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of a 32-bit fixed-point coordinate. WGSL: `owen_scramble`.
pub fn owen_scramble(x: u32, seed: u32) -> u32 {
    lk_permute(x.reverse_bits(), seed).reverse_bits()
}

/// Sobol dimension 0 (van der Corput) and 1 (primitive polynomial x + 1) of point i, as
/// 32-bit fixed-point fractions. WGSL: `sobol2`.
pub fn sobol2(i: u32) -> [u32; 2] {
    let mut x1 = 0u32;
    let mut v = 1u32 << 31;
    let mut bits = i;
    while bits != 0 {
        if bits & 1 != 0 {
            x1 ^= v;
        }
        v ^= v >> 1;
        bits >>= 1;
    }
    [i.reverse_bits(), x1]
}

/// The seed of one group's scrambles. WGSL: `group_seed`.
pub fn group_seed(seed: u32, group: u32) -> u32 {
    hash_u32(seed ^ hash_u32(group.wrapping_add(0x9e37_79b9)))
}

/// Unit coordinates in (0, 1) of sample `i` of a group: the index is shuffled, then each
/// dimension is Owen-scrambled; 24 bits, so the value is exact in f32 and f64. WGSL: `unit2`.
pub fn unit2(i: u32, seed: u32) -> [f32; 2] {
    let shuffled = owen_scramble(i, hash_u32(seed ^ 0x5851_f42d));
    let s = sobol2(shuffled);
    let u0 = owen_scramble(s[0], hash_u32(seed ^ 0x4c95_7f2d));
    let u1 = owen_scramble(s[1], hash_u32(seed ^ 0x2545_f491));
    let scale = 1.0 / 16_777_216.0;
    [
        ((u0 >> 8) as f32 + 0.5) * scale,
        ((u1 >> 8) as f32 + 0.5) * scale,
    ]
}
