// Philox4x32-10 keyed by (seed, stream), as in src/rng.rs: any random number is a pure function
// of its position, so the GPU draws exactly the numbers the CPU draws.
//   a, b = the seed's low and high words; c = the stream; d = the offset's low word, k = its high
//   word; rows = how many numbers; cols = `upper` for indices.

fn philox(ctr_in: vec4<u32>, key_in: vec2<u32>) -> vec4<u32> {
    var c = ctr_in;
    var k = key_in;
    for (var i = 0; i < 10; i++) {
        let p0 = mul_wide(0xD2511F53u, c.x);
        let p1 = mul_wide(0xCD9E8D57u, c.z);
        c = vec4<u32>(p1.y ^ c.y ^ k.x, p1.x, p0.y ^ c.w ^ k.y, p0.x);
        k = k + vec2<u32>(0x9E3779B9u, 0xBB67AE85u);
    }
    return c;
}

// The 64-bit product of two 32-bit words as (low, high).
fn mul_wide(a: u32, b: u32) -> vec2<u32> {
    let a_lo = a & 0xFFFFu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xFFFFu;
    let b_hi = b >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xFFFFu) + lo_hi;
    let lo = (cross << 16u) | (lo_lo & 0xFFFFu);
    let hi = hi_hi + (hi_lo >> 16u) + (cross >> 16u);
    return vec2<u32>(lo, hi);
}

// Block `block` (a 64-bit number as low, high) of the stream of seed (a, b) + run.
fn block(lo: u32, hi: u32, run: u32) -> vec4<u32> {
    let seed_lo = P.a + run;
    let seed_hi = P.b + select(0u, 1u, seed_lo < P.a);
    return philox(vec4<u32>(lo, hi, P.c, 0u), vec2<u32>(seed_lo, seed_hi));
}

// Position offset + i as (low, high).
fn position(i: u32) -> vec2<u32> {
    let lo = P.d + i;
    let carry = select(0u, 1u, lo < P.d);
    return vec2<u32>(lo, P.k + carry);
}

// A 64-bit position divided by 2 or 4.
fn shift_down(pos: vec2<u32>, bits: u32) -> vec2<u32> {
    return vec2<u32>((pos.x >> bits) | (pos.y << (32u - bits)), pos.y >> bits);
}

// Standard normals: Box–Muller on block position / 2, cosine for even positions, sine for odd;
// `cols` numbers per run, run r from the stream of seed + r. With e = 1, a second draw of as
// many follows in out0 (runs stacked), at the `cols` positions of each run after the first's.
@compute @workgroup_size(256)
fn normal(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows * (1u + P.e)) {
        return;
    }
    let draw = i / P.rows;
    let n = i % P.rows;
    let pos = position(n % P.cols + draw * P.cols);
    let b = shift_down(pos, 1u);
    let w = block(b.x, b.y, n / P.cols);
    let u1 = (f32(w.x >> 8u) + 1.0) * (1.0 / 16777216.0);
    let u2 = f32(w.y >> 8u) * (1.0 / 16777216.0);
    let r = sqrt(-2.0 * log(u1));
    let theta = 6.28318530717958647692 * u2;
    out0[i] = select(r * sin(theta), r * cos(theta), (pos.x & 1u) == 0u);
}

// Uniform index i in [0, cols) of run `run`'s stream: multiply-shift of word position % 4 of
// block position / 4.
fn below_at(i: u32, run: u32) -> u32 {
    let pos = position(i);
    let b = shift_down(pos, 2u);
    let w = block(b.x, b.y, run)[pos.x & 3u];
    return mul_wide(w, P.cols).y;
}

// Uniform indices in [0, cols).
@compute @workgroup_size(256)
fn below(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= P.rows) {
        return;
    }
    out0[i] = f32(below_at(i, 0u));
}

// A replay batch: for each of p runs, `rows` rows drawn from its own stream (seed + run) among
// the first cols of its h rows, of up to three blocks ([p, h, ·], in0–in2 of e, f and g
// columns) into out0–out2 ([p, rows, ·]).
@compute @workgroup_size(256)
fn sample_rows(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    let width = P.e + P.f + P.g;
    if (i >= P.p * P.rows * width) {
        return;
    }
    let row = i / width;
    let j = i % width;
    let run = row / P.rows;
    let at = run * P.h + below_at(row % P.rows, run);
    if (j < P.e) {
        out0[row * P.e + j] = in0[at * P.e + j];
    } else if (j < P.e + P.f) {
        out1[row * P.f + j - P.e] = in1[at * P.f + j - P.e];
    } else {
        out2[row * P.g + j - P.e - P.f] = in2[at * P.g + j - P.e - P.f];
    }
}
