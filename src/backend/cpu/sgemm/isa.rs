//! The two sets of vector instructions the tile is written in: AVX-512F's sixteen lanes in 32
//! registers, and AVX2's eight in sixteen with FMA's fused multiply-adds (x86-64 machines without
//! AVX-512, such as AMD's before Zen 4). The tile's code is one, generic over [`Isa`]; each set
//! gives it its vector moves and arithmetic, its tile's height and its product's entry point,
//! compiled for those instructions.

use std::arch::x86_64::*;

use super::Operands;

/// One set of vector instructions, as the tile uses them.
///
/// Every method is `#[inline(always)]` and is inlined into the entry point [`Isa::product`],
/// which alone is compiled for the instructions (`#[target_feature]`): the intrinsics inline only
/// there, and the generic code that calls these methods is inlined into it with them.
///
/// SAFETY (every method): the machine has the instructions ([`Isa::present`]); a pointer's
/// numbers, as each method describes them, are there to read or write.
pub(crate) trait Isa {
    /// A vector of [`Self::LANES`] numbers.
    type V: Copy;
    /// Which of a vector's lanes a masked move touches.
    type Mask: Copy;
    /// Numbers in a vector.
    const LANES: usize;
    /// Rows of C in a tile: with two vectors of C's row each, 2·MR accumulators, two vectors of B
    /// and a broadcast of A or two stay within the registers (24 + 4 of 32; 12 + 3 of 16).
    const MR: usize;
    /// Whether the tile hides its rows' offsets in A from the optimiser (in `Tile::rows`):
    /// where the accumulators leave no register to spare, offsets it can see through lead the
    /// compiler to rebuild the rows' addresses at every step and to spill an accumulator.
    const HIDE_ROW_OFFSETS: bool;
    /// Greatest depth of one pass over B. A deeper product takes several passes of equal depth,
    /// each continuing the chains where the last stopped. A packed panel of B (at most KC × 2·LANES
    /// numbers) stays in the first-level cache beside the rows of A streaming past it.
    const KC: usize;
    /// The instructions' name, for messages.
    const NAME: &'static str;

    /// Whether this machine has the instructions.
    fn present() -> bool;
    /// [`super::product`]'s blocked loops and narrow paths for operands it has checked, into C's
    /// m×n numbers at `c`, compiled for these instructions.
    ///
    /// SAFETY: the operands' strides stay within their slices, `c` has m·n numbers to write, and
    /// the machine has the instructions.
    unsafe fn product(operands: &Operands, c: *mut f32);
    /// [`super::chains`], compiled for these instructions.
    ///
    /// SAFETY: the machine has the instructions.
    unsafe fn chains(steps: usize, start: f32) -> [f32; super::CHAINS];

    /// A vector of zeros.
    unsafe fn zero() -> Self::V;
    /// The LANES numbers at `p`.
    unsafe fn load(p: *const f32) -> Self::V;
    /// `p[..LANES] ← v`.
    unsafe fn store(p: *mut f32, v: Self::V);
    /// The first `count` lanes (all of them from LANES on).
    unsafe fn mask(count: usize) -> Self::Mask;
    /// The numbers at `p` in the mask's lanes, zeros in the others (whose addresses are not read).
    unsafe fn load_masked(mask: Self::Mask, p: *const f32) -> Self::V;
    /// `p[i] ← v[i]` for the mask's lanes i; the others' addresses are not written.
    unsafe fn store_masked(p: *mut f32, mask: Self::Mask, v: Self::V);
    /// `x` in every lane.
    unsafe fn splat(x: f32) -> Self::V;
    /// `a·b + c`, rounded once, lane by lane.
    unsafe fn fmadd(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// The sum of the lanes, always in the same order.
    unsafe fn sum(v: Self::V) -> f32;
    /// `to`'s first `depth` rows of LANES numbers, `to_row` apart, ← the transpose of the
    /// `columns` × `depth` block at `from` (rows `from_row` apart), zeros in place of columns
    /// past `columns`, for `columns`, `depth` ≤ LANES.
    unsafe fn transpose_block(
        from: *const f32,
        from_row: usize,
        columns: usize,
        depth: usize,
        to: *mut f32,
        to_row: usize,
    );
}

/// AVX-512F: sixteen lanes, a 12×32 tile.
pub(crate) struct Avx512;

/// AVX2 with FMA: eight lanes, a 6×16 tile.
pub(crate) struct Avx2;

/// Bits for the first `count` of a vector's 16 lanes.
fn lanes16(count: usize) -> u16 {
    if count >= 16 {
        u16::MAX
    } else {
        ((1u32 << count) - 1) as u16
    }
}

impl Isa for Avx512 {
    type V = __m512;
    type Mask = u16;
    const LANES: usize = 16;
    const MR: usize = 12;
    /// Hidden, twelve offsets ask for twelve of the sixteen general registers, and the update ran
    /// 5 to 10 % slower on Zen 5 (docs/performance.md); 32 vector registers leave room for the
    /// compiler's running addresses.
    const HIDE_ROW_OFFSETS: bool = false;
    /// The network's depths of 300 and 256 in two passes of 150 and 128: a panel of at most
    /// 20 KiB in a 48 KiB cache (one pass of 256, a 32 KiB panel, measured slower:
    /// docs/performance-history.md).
    const KC: usize = 160;
    const NAME: &'static str = "AVX-512";

    fn present() -> bool {
        is_x86_feature_detected!("avx512f")
    }

    unsafe fn product(operands: &Operands, c: *mut f32) {
        #[target_feature(enable = "avx512f")]
        unsafe fn compiled(operands: &Operands, c: *mut f32) {
            super::checked::<Avx512>(operands, c)
        }
        compiled(operands, c)
    }

    unsafe fn chains(steps: usize, start: f32) -> [f32; super::CHAINS] {
        #[target_feature(enable = "avx512f")]
        unsafe fn compiled(steps: usize, start: f32) -> [f32; super::CHAINS] {
            super::chains::<Avx512>(steps, start)
        }
        compiled(steps, start)
    }

    #[inline(always)]
    unsafe fn zero() -> __m512 {
        _mm512_setzero_ps()
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> __m512 {
        _mm512_loadu_ps(p)
    }
    #[inline(always)]
    unsafe fn store(p: *mut f32, v: __m512) {
        _mm512_storeu_ps(p, v)
    }
    #[inline(always)]
    unsafe fn mask(count: usize) -> u16 {
        lanes16(count)
    }
    #[inline(always)]
    unsafe fn load_masked(mask: u16, p: *const f32) -> __m512 {
        _mm512_maskz_loadu_ps(mask, p)
    }
    #[inline(always)]
    unsafe fn store_masked(p: *mut f32, mask: u16, v: __m512) {
        _mm512_mask_storeu_ps(p, mask, v)
    }
    #[inline(always)]
    unsafe fn splat(x: f32) -> __m512 {
        _mm512_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn fmadd(a: __m512, b: __m512, c: __m512) -> __m512 {
        _mm512_fmadd_ps(a, b, c)
    }
    #[inline(always)]
    unsafe fn sum(v: __m512) -> f32 {
        _mm512_reduce_add_ps(v)
    }

    #[inline(always)]
    unsafe fn transpose_block(
        from: *const f32,
        from_row: usize,
        columns: usize,
        depth: usize,
        to: *mut f32,
        to_row: usize,
    ) {
        let mask = lanes16(depth);
        let mut r = [_mm512_setzero_ps(); 16];
        // Whole rows load plainly, as AVX2's do: the masked load of a whole row took a quarter
        // more of the transposed packing's time inside the update.
        for (i, row) in r.iter_mut().enumerate().take(columns) {
            let at = from.add(i * from_row);
            *row = if depth == 16 { _mm512_loadu_ps(at) } else { _mm512_maskz_loadu_ps(mask, at) };
        }
        // Pairs, then fours, then 128-bit lanes, then their halves: the usual 16×16 transpose.
        let mut t = [_mm512_setzero_ps(); 16];
        for i in 0..8 {
            t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
            t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
        }
        for i in 0..4 {
            let (a, b, c, d) = (t[4 * i], t[4 * i + 1], t[4 * i + 2], t[4 * i + 3]);
            r[4 * i] = _mm512_shuffle_ps::<0x44>(a, c);
            r[4 * i + 1] = _mm512_shuffle_ps::<0xEE>(a, c);
            r[4 * i + 2] = _mm512_shuffle_ps::<0x44>(b, d);
            r[4 * i + 3] = _mm512_shuffle_ps::<0xEE>(b, d);
        }
        for g in 0..2 {
            for i in 0..4 {
                t[8 * g + i] = _mm512_shuffle_f32x4::<0x88>(r[8 * g + i], r[8 * g + 4 + i]);
                t[8 * g + 4 + i] = _mm512_shuffle_f32x4::<0xDD>(r[8 * g + i], r[8 * g + 4 + i]);
            }
        }
        for i in 0..8 {
            r[i] = _mm512_shuffle_f32x4::<0x88>(t[i], t[8 + i]);
            r[8 + i] = _mm512_shuffle_f32x4::<0xDD>(t[i], t[8 + i]);
        }
        for (s, row) in r.iter().enumerate().take(depth) {
            _mm512_storeu_ps(to.add(s * to_row), *row);
        }
    }
}

/// Eight lanes on, eight off: the mask of the first `count` lanes is the eight numbers from
/// `8 − count` in.
static LANES8: [i32; 16] = [-1, -1, -1, -1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0];

impl Isa for Avx2 {
    type V = __m256;
    type Mask = __m256i;
    const LANES: usize = 8;
    /// Six rows: twelve accumulators, two vectors of B and one broadcast fill fifteen of the
    /// sixteen registers, and each step's twelve multiply-adds pay for eight loads (five rows'
    /// ten paid for seven). Only with the rows' offsets hidden: known offsets made the compiler
    /// spill an accumulator at every step, and the products ran at half speed.
    const MR: usize = 6;
    const HIDE_ROW_OFFSETS: bool = true;
    /// The network's depths in one pass: a panel of at most 20 KiB (300 × 16 numbers) in a
    /// 32 KiB cache.
    const KC: usize = 320;
    const NAME: &'static str = "AVX2";

    fn present() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    unsafe fn product(operands: &Operands, c: *mut f32) {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn compiled(operands: &Operands, c: *mut f32) {
            super::checked::<Avx2>(operands, c)
        }
        compiled(operands, c)
    }

    unsafe fn chains(steps: usize, start: f32) -> [f32; super::CHAINS] {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn compiled(steps: usize, start: f32) -> [f32; super::CHAINS] {
            super::chains::<Avx2>(steps, start)
        }
        compiled(steps, start)
    }

    #[inline(always)]
    unsafe fn zero() -> __m256 {
        _mm256_setzero_ps()
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> __m256 {
        _mm256_loadu_ps(p)
    }
    #[inline(always)]
    unsafe fn store(p: *mut f32, v: __m256) {
        _mm256_storeu_ps(p, v)
    }
    #[inline(always)]
    unsafe fn mask(count: usize) -> __m256i {
        _mm256_loadu_si256(LANES8.as_ptr().add(8 - count.min(8)).cast())
    }
    #[inline(always)]
    unsafe fn load_masked(mask: __m256i, p: *const f32) -> __m256 {
        _mm256_maskload_ps(p, mask)
    }
    #[inline(always)]
    unsafe fn store_masked(p: *mut f32, mask: __m256i, v: __m256) {
        _mm256_maskstore_ps(p, mask, v)
    }
    #[inline(always)]
    unsafe fn splat(x: f32) -> __m256 {
        _mm256_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn fmadd(a: __m256, b: __m256, c: __m256) -> __m256 {
        _mm256_fmadd_ps(a, b, c)
    }
    #[inline(always)]
    unsafe fn sum(v: __m256) -> f32 {
        // Halves, then pairs, then the last two.
        let four = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
        let two = _mm_add_ps(four, _mm_movehl_ps(four, four));
        _mm_cvtss_f32(_mm_add_ss(two, _mm_shuffle_ps::<1>(two, two)))
    }

    #[inline(always)]
    unsafe fn transpose_block(
        from: *const f32,
        from_row: usize,
        columns: usize,
        depth: usize,
        to: *mut f32,
        to_row: usize,
    ) {
        let mask = Self::mask(depth);
        let mut r = [_mm256_setzero_ps(); 8];
        // Whole rows load plainly (a masked load is the slower on AMD's processors).
        let plain = depth >= 8;
        for (i, row) in r.iter_mut().enumerate().take(columns) {
            *row = if plain {
                _mm256_loadu_ps(from.add(i * from_row))
            } else {
                _mm256_maskload_ps(from.add(i * from_row), mask)
            };
        }
        // Pairs, then fours within each 128-bit half, then the halves: the usual 8×8 transpose.
        let mut t = [_mm256_setzero_ps(); 8];
        for i in 0..4 {
            t[2 * i] = _mm256_unpacklo_ps(r[2 * i], r[2 * i + 1]);
            t[2 * i + 1] = _mm256_unpackhi_ps(r[2 * i], r[2 * i + 1]);
        }
        for i in 0..2 {
            let (a, b, c, d) = (t[4 * i], t[4 * i + 1], t[4 * i + 2], t[4 * i + 3]);
            r[4 * i] = _mm256_shuffle_ps::<0x44>(a, c);
            r[4 * i + 1] = _mm256_shuffle_ps::<0xEE>(a, c);
            r[4 * i + 2] = _mm256_shuffle_ps::<0x44>(b, d);
            r[4 * i + 3] = _mm256_shuffle_ps::<0xEE>(b, d);
        }
        for i in 0..4 {
            t[i] = _mm256_permute2f128_ps::<0x20>(r[i], r[4 + i]);
            t[4 + i] = _mm256_permute2f128_ps::<0x31>(r[i], r[4 + i]);
        }
        for (s, row) in t.iter().enumerate().take(depth) {
            _mm256_storeu_ps(to.add(s * to_row), *row);
        }
    }
}
