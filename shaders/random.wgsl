// Philox4x32-10 keyed by (seed, stream), as in src/rng.rs: any random number is a pure function
// of its position, so the GPU draws exactly the numbers the CPU draws. Run r of a draw uses the
// seed seeds[r] (low and high words), its own run's seed.

struct DrawParams {
    // How many numbers (normal, below) or rows per run (sample_rows).
    count: u32,
    // Numbers per run (normal; run r draws from the stream of seeds[r]).
    per_run: u32,
    // Indices are drawn in [0, upper).
    upper: u32,
    stream: u32,
    // The position of the first number.
    offset_lo: u32,
    offset_hi: u32,
    // normal: 1 draws a second set of as many after the first (runs stacked).
    pair: u32,
    // sample_rows: the runs, each run's rows in the blocks, and the blocks' columns.
    runs: u32,
    capacity: u32,
    width0: u32,
    width1: u32,
    width2: u32,
    // sample_rows: 1 draws each batch's rows without replacement.
    distinct: u32,
}

@group(0) @binding(0) var<uniform> draw: DrawParams;
@group(0) @binding(1) var<storage, read> block0: array<f32>;
@group(0) @binding(2) var<storage, read> block1: array<f32>;
@group(0) @binding(3) var<storage, read> block2: array<f32>;
@group(0) @binding(4) var<storage, read> seeds: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read_write> numbers: array<f32>;
@group(0) @binding(5) var<storage, read_write> drawn0: array<f32>;
@group(0) @binding(6) var<storage, read_write> drawn1: array<f32>;
@group(0) @binding(7) var<storage, read_write> drawn2: array<f32>;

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

// Block `block` (a 64-bit number as low, high) of run `run`'s stream.
fn block(lo: u32, hi: u32, run: u32) -> vec4<u32> {
    return philox(vec4<u32>(lo, hi, draw.stream, 0u), seeds[run]);
}

// Position offset + i as (low, high).
fn position(i: u32) -> vec2<u32> {
    let lo = draw.offset_lo + i;
    let carry = select(0u, 1u, lo < draw.offset_lo);
    return vec2<u32>(lo, draw.offset_hi + carry);
}

// A 64-bit position divided by 2 or 4.
fn shift_down(pos: vec2<u32>, bits: u32) -> vec2<u32> {
    return vec2<u32>((pos.x >> bits) | (pos.y << (32u - bits)), pos.y >> bits);
}

// Standard normals: Box–Muller on block position / 2, cosine for even positions, sine for odd;
// `per_run` numbers per run, run r from the stream of seeds[r]. With pair = 1, a second draw of
// as many follows in `numbers` (runs stacked), at the `per_run` positions of each run after the
// first's.
@compute @workgroup_size(256)
fn normal(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= draw.count * (1u + draw.pair)) {
        return;
    }
    let second = i / draw.count;
    let n = i % draw.count;
    let pos = position(n % draw.per_run + second * draw.per_run);
    let b = shift_down(pos, 1u);
    let w = block(b.x, b.y, n / draw.per_run);
    let u1 = (f32(w.x >> 8u) + 1.0) * (1.0 / 16777216.0);
    let u2 = f32(w.y >> 8u) * (1.0 / 16777216.0);
    let r = sqrt(-2.0 * log(u1));
    let theta = 6.28318530717958647692 * u2;
    numbers[i] = select(r * sin(theta), r * cos(theta), (pos.x & 1u) == 0u);
}

// Uniform index i in [0, upper) of run `run`'s stream: multiply-shift of word position % 4 of
// block position / 4.
fn below_at(i: u32, run: u32) -> u32 {
    let pos = position(i);
    let b = shift_down(pos, 2u);
    let w = block(b.x, b.y, run)[pos.x & 3u];
    return mul_wide(w, draw.upper).y;
}

// Uniform indices in [0, upper).
@compute @workgroup_size(256)
fn below(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= draw.count) {
        return;
    }
    numbers[i] = f32(below_at(i, 0u));
}

// Row i of a batch of distinct rows in [0, upper) of run `run`'s stream, the batch's first draw
// at the offset: i's image under an eight-round Feistel permutation of the smallest even number
// of bits that holds `upper`, keyed by the stream and the offset, walked along its cycle until it
// lands below `upper` (the CPU's rng::distinct_below).
fn distinct_below(i: u32, run: u32) -> u32 {
    let upper = draw.upper;
    let bits = max(2u, 32u - countLeadingZeros(upper - 1u));
    let half = (bits + 1u) / 2u;
    let mask = (1u << half) - 1u;
    var x = i;
    loop {
        var left = x >> half;
        var right = x & mask;
        for (var round = 0u; round < 8u; round++) {
            let ctr = vec4<u32>(right, draw.offset_lo, draw.offset_hi, draw.stream | ((round + 1u) << 16u));
            let f = philox(ctr, seeds[run]).x & mask;
            let l = right;
            right = left ^ f;
            left = l;
        }
        x = (left << half) | right;
        if (x < upper) {
            break;
        }
    }
    return x;
}

// A replay batch: for each run, `count` rows drawn from its own stream (seeds[run]) among the
// first `upper` of its `capacity` rows, of up to three blocks ([runs, capacity, width0..2])
// into drawn0–drawn2 ([runs, count, ·]).
@compute @workgroup_size(256)
fn sample_rows(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    let w0 = draw.width0;
    let w1 = draw.width1;
    let w2 = draw.width2;
    let width = w0 + w1 + w2;
    if (i >= draw.runs * draw.count * width) {
        return;
    }
    let row = i / width;
    let j = i % width;
    let run = row / draw.count;
    var drawn: u32;
    if (draw.distinct == 1u) {
        drawn = distinct_below(row % draw.count, run);
    } else {
        drawn = below_at(row % draw.count, run);
    }
    let at = run * draw.capacity + drawn;
    if (j < w0) {
        drawn0[row * w0 + j] = block0[at * w0 + j];
    } else if (j < w0 + w1) {
        drawn1[row * w1 + j - w0] = block1[at * w1 + j - w0];
    } else {
        drawn2[row * w2 + j - w0 - w1] = block2[at * w2 + j - w0 - w1];
    }
}
