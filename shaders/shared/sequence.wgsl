// Candidates from their index. Twin of src/search/sequence.rs: same functions, same order.

// Rust: hash_u32
fn hash_u32(x_in: u32) -> u32 {
    var x = x_in;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

// Rust: lk_permute
fn lk_permute(x_in: u32, seed: u32) -> u32 {
    var x = x_in + seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

// Rust: owen_scramble
fn owen_scramble(x: u32, seed: u32) -> u32 {
    return reverseBits(lk_permute(reverseBits(x), seed));
}

// Rust: sobol2
fn sobol2(i: u32) -> vec2<u32> {
    var x1 = 0u;
    var v = 1u << 31u;
    var bits = i;
    while bits != 0u {
        if (bits & 1u) != 0u {
            x1 ^= v;
        }
        v ^= v >> 1u;
        bits >>= 1u;
    }
    return vec2<u32>(reverseBits(i), x1);
}

// Rust: group_seed
fn group_seed(seed: u32, group: u32) -> u32 {
    return hash_u32(seed ^ hash_u32(group + 0x9e3779b9u));
}

// Rust: unit2
fn unit2(i: u32, seed: u32) -> vec2<f32> {
    let shuffled = owen_scramble(i, hash_u32(seed ^ 0x5851f42du));
    let s = sobol2(shuffled);
    let u0 = owen_scramble(s.x, hash_u32(seed ^ 0x4c957f2du));
    let u1 = owen_scramble(s.y, hash_u32(seed ^ 0x2545f491u));
    let scale = 1.0 / 16777216.0;
    return vec2<f32>((f32(u0 >> 8u) + 0.5) * scale, (f32(u1 >> 8u) + 0.5) * scale);
}
