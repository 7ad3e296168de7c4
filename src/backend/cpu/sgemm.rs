//! The `f32` product on AVX-512 machines: a 12×32 register tile, so that each step of the inner
//! loop does 24 fused multiply-adds for two loads of B and twelve broadcasts of A.
//!
//! matrixmultiply's AVX-512 tile is 16×16: sixteen multiply-adds for one load of B and sixteen
//! broadcasts, so its loop waits on loads as much as on arithmetic, and it packs every operand.
//! This tile reads A in place where its columns are contiguous, packs B into panels that start on
//! cache lines, and does the update's 256×300×300 products 1.5–1.8× as fast on the development
//! machine with operands in cache, its whole update about 1.4× (docs/performance.md).
//!
//! Narrow products (C with one to sixteen columns: the heads) would fill a few lanes of each
//! tile. One of a transposed A (a head's weight gradient) is computed as its transpose, so that
//! C's many rows fill the lanes; one of a row-major A (a head's forward pass) as dot products of
//! A's rows, read in place. A transposed B is packed in 16×16 blocks moved through registers.
//!
//! Each number of C is one chain of fused multiply-adds over k in order, from zero, whatever the
//! shape, tile or thread; in a head's forward pass, sixteen such chains over every sixteenth step
//! of k, summed in a fixed order. Either way a product split by rows gives the same numbers as
//! the whole, and the result does not depend on where C's block falls in the tiles. Machines
//! without AVX-512 use matrixmultiply.

use std::arch::x86_64::*;
use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::sync::OnceLock;

/// Rows of C in a tile.
const MR: usize = 12;
/// Columns of C in a tile: two 16-lane vectors.
const NR: usize = 32;
/// Greatest depth of one pass over B. A deeper product takes several passes of equal depth, each
/// continuing the chains where the last stopped: the network's depths of 300 and 256 take two of
/// 150 and 128. A packed panel of B (at most KC×NR, 20 KiB) then stays in the first-level cache
/// (48 KiB here) beside the rows of A streaming past it; one pass of 256 did the weight gradient
/// 0.9× as fast (docs/performance.md).
const KC: usize = 160;
/// Rows of A packed at a time, where A must be packed (its columns not contiguous): all the rows
/// of the network's products (at most 300), 300 KiB in the second-level cache.
const MC: usize = 312;

/// Whether this machine runs the AVX-512 tile (decided once).
pub(super) fn available() -> bool {
    static AVX512: OnceLock<bool> = OnceLock::new();
    *AVX512.get_or_init(|| is_x86_feature_detected!("avx512f"))
}

/// Products with at most this many columns take the narrow paths: as their transpose where A is
/// a transpose, as dot products where A is row-major.
const NARROW: usize = 16;

thread_local! {
    /// Each thread's packed panels of B and of A, kept between products.
    static PACKED: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    /// Each thread's scratch for a narrow product: its transposed C, or B's columns together.
    static TRANSPOSED: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `C ← A·B` for an m×k A and k×n B read through their strides (non-negative) and a row-major
/// m×n C, every number of which is written. Call only where [`available`].
#[allow(clippy::too_many_arguments)]
pub(super) fn product(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: isize,
    csa: isize,
    b: &[f32],
    rsb: isize,
    csb: isize,
    c: &mut [MaybeUninit<f32>],
) {
    assert!(available(), "the AVX-512 product runs only where AVX-512 is");
    assert!(c.len() >= m * n, "C holds m·n numbers");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c[..m * n].fill(MaybeUninit::new(0.0));
        return;
    }
    let reach = |rows: usize, cols: usize, rs: isize, cs: isize| {
        assert!(rs >= 0 && cs >= 0, "strides are non-negative");
        (rows - 1) * rs as usize + (cols - 1) * cs as usize
    };
    assert!(reach(m, k, rsa, csa) < a.len(), "A's strides stay within A");
    assert!(reach(k, n, rsb, csb) < b.len(), "B's strides stay within B");
    let (rsa, csa, rsb, csb) = (rsa as usize, csa as usize, rsb as usize, csb as usize);
    if n <= NARROW && csa == 1 && rsa != 1 {
        // A narrow C of a row-major A (a head's forward x·W): each number a dot product of a
        // row of A, read in place, with a column of B, copied together first (B is small).
        // Chosen by the layout alone, not by m, so rows computed apart take the same path.
        return TRANSPOSED.with_borrow_mut(|columns| {
            columns.clear();
            columns.extend((0..n).flat_map(|j| (0..k).map(move |kk| b[kk * rsb + j * csb])));
            // SAFETY: A's m rows of k numbers are `rsa` apart within `a` (checked above),
            // `columns` holds n·k numbers, C m·n; AVX-512F is present.
            unsafe { dots(m, k, n, a.as_ptr(), rsa, columns.as_ptr(), c.as_mut_ptr().cast()) }
        });
    }
    if n <= NARROW && m >= NR && rsa == 1 {
        // A narrow C of a transposed A (a head's weight gradient xᵀ·dz): C's columns would fill
        // a few lanes of each tile, so compute Cᵀ = Bᵀ·Aᵀ, whose rows are C's few columns and
        // whose B is A's contiguous columns. Each number is the same chain as in C.
        return TRANSPOSED.with_borrow_mut(|t| {
            t.clear();
            t.reserve(n * m);
            // SAFETY: Cᵀ's n·m numbers are all written by `blocked` before they are read.
            blocked(n, k, m, b, csb, rsb, a, csa, rsa, t.spare_capacity_mut().as_mut_ptr().cast());
            unsafe { t.set_len(n * m) };
            for (i, row) in c[..m * n].chunks_exact_mut(n).enumerate() {
                for (j, cell) in row.iter_mut().enumerate() {
                    cell.write(t[j * m + i]);
                }
            }
        });
    }
    blocked(m, k, n, a, rsa, csa, b, rsb, csb, c.as_mut_ptr().cast());
}

/// C (m×n, row-major at `c`) ← the dot products of A's rows (`rsa` apart at `a`, k numbers each)
/// with B's columns (k numbers each, one after another at `columns`): for each number, sixteen
/// chains of fused multiply-adds over every sixteenth step of k, in order, then summed in a fixed
/// order, so a row's numbers do not depend on the rows beside it.
///
/// SAFETY: the caller guarantees those reads and writes, and that AVX-512F is present.
#[target_feature(enable = "avx512f")]
unsafe fn dots(m: usize, k: usize, n: usize, a: *const f32, rsa: usize, columns: *const f32, c: *mut f32) {
    const ROWS: usize = 4;
    let (whole, tail) = (k / 16, lanes(k % 16));
    for i in (0..m).step_by(ROWS) {
        let height = ROWS.min(m - i);
        // Rows past the last repeat it, so every read stays in A.
        let row: [*const f32; ROWS] = std::array::from_fn(|r| a.add((i + r.min(height - 1)) * rsa));
        for j in 0..n {
            let column = columns.add(j * k);
            let mut acc = [_mm512_setzero_ps(); ROWS];
            for s in 0..whole {
                let w = _mm512_loadu_ps(column.add(16 * s));
                for (sum, &x) in acc.iter_mut().zip(&row) {
                    *sum = _mm512_fmadd_ps(_mm512_loadu_ps(x.add(16 * s)), w, *sum);
                }
            }
            if tail != 0 {
                let w = _mm512_maskz_loadu_ps(tail, column.add(16 * whole));
                for (sum, &x) in acc.iter_mut().zip(&row) {
                    *sum = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(tail, x.add(16 * whole)), w, *sum);
                }
            }
            for (r, sum) in acc.iter().enumerate().take(height) {
                *c.add((i + r) * n + j) = _mm512_reduce_add_ps(*sum);
            }
        }
    }
}

/// [`product`]'s blocked loops, for operands checked there, into the m×n block at `c`.
#[allow(clippy::too_many_arguments)]
fn blocked(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: usize,
    csa: usize,
    b: &[f32],
    rsb: usize,
    csb: usize,
    c: *mut f32,
) {
    PACKED.with_borrow_mut(|(packed_b, packed_a)| {
        let panels = n.div_ceil(NR);
        let depth = k.div_ceil(k.div_ceil(KC));
        for k0 in (0..k).step_by(depth) {
            let kc = depth.min(k - k0);
            let continues = k0 > 0;
            // B is packed, panel p `p · kc · NR` numbers in, even where its rows are contiguous:
            // read in place, rows 300 numbers apart straddle cache lines, so that most loads of
            // a vector touch two, and the packed panels gave the products 1.07–1.13× the speed.
            // Not for a few rows of A (acting, a head's weight gradient as its transpose): each
            // number of B then serves at most sixteen, and its packing would cost more than the
            // loads it speeds up; such a B's contiguous rows are read in place, `b_row` apart.
            let in_place = csb == 1 && m <= NARROW;
            let (b_block, panel_offset, b_row) = if in_place {
                (b[k0 * rsb..].as_ptr(), NR, rsb)
            } else {
                // SAFETY: AVX-512F is present wherever this module's product runs.
                let start = unsafe { pack_b(&b[k0 * rsb..], kc, n, rsb, csb, packed_b) };
                (packed_b[start..].as_ptr(), kc * NR, NR)
            };
            let mut i0 = 0;
            while i0 < m {
                // Rows of A with contiguous columns are read in place; others are packed first.
                // Either way tile r0's numbers start `r0 · tile_offset` in, rows `a_row` apart,
                // steps `a_step` apart.
                let (rows, a_block, tile_offset, a_row, a_step) = if csa == 1 {
                    (m - i0, a[i0 * rsa + k0..].as_ptr(), rsa, rsa, 1)
                } else {
                    let rows = MC.min(m - i0);
                    // SAFETY: as for `pack_b`.
                    unsafe { pack_a(&a[i0 * rsa + k0 * csa..], rows, kc, rsa, csa, packed_a) };
                    (rows, packed_a.as_ptr(), kc, 1, MR)
                };
                // Each panel of B stays in the first-level cache while every tile of rows
                // passes over it.
                for p in 0..panels {
                    let j0 = p * NR;
                    let width = NR.min(n - j0);
                    for r0 in (0..rows).step_by(MR) {
                        let height = MR.min(rows - r0);
                        // A last panel narrower than NR read in place ends where B's rows do.
                        let tile = match (height, in_place && width < NR) {
                            (1, false) => tile::<1, false>,
                            (1, true) => tile::<1, true>,
                            (2, false) => tile::<2, false>,
                            (2, true) => tile::<2, true>,
                            (3 | 4, false) => tile::<4, false>,
                            (3 | 4, true) => tile::<4, true>,
                            (5..=8, false) => tile::<8, false>,
                            (5..=8, true) => tile::<8, true>,
                            (_, false) => tile::<MR, false>,
                            (_, true) => tile::<MR, true>,
                        };
                        // SAFETY: the tile reads `kc` steps of A's rows i0 + r0 … (in A, or in
                        // its packing) and of the panel's NR columns (in its packing) or `width`
                        // (in B), and writes `height` rows of `width` numbers of C from row
                        // i0 + r0, column j0, all within the m×n block.
                        unsafe {
                            tile(
                                kc,
                                a_block.add(r0 * tile_offset),
                                a_row,
                                a_step,
                                b_block.add(p * panel_offset),
                                b_row,
                                c.add((i0 + r0) * n + j0),
                                n,
                                height,
                                width,
                                continues,
                            )
                        };
                    }
                }
                i0 += rows;
            }
        }
    });
}

/// Pack `kc` rows of B (from `b`) into panels of NR columns, each kc×NR row-major, the last one
/// padded with zeros, from the returned position of `packed`, which starts a cache line. `packed`
/// is never shrunk: every number a panel holds is written here. Compiled for AVX-512F, so that the
/// vector moves of each row inline (called one by one, they took 9 % of a real run's samples).
#[target_feature(enable = "avx512f")]
fn pack_b(b: &[f32], kc: usize, n: usize, rsb: usize, csb: usize, packed: &mut Vec<f32>) -> usize {
    let len = n.div_ceil(NR) * kc * NR;
    // Sixteen numbers to a 64-byte line: at most fifteen before the first whole line. Never
    // shrunk, so that products of other sizes between two of this one do not fill it again.
    packed.resize(packed.len().max(len + 15), 0.0);
    let start = match packed.as_ptr().align_offset(64) {
        start @ 0..=15 => start,
        _ => 0, // (allowed to be unknown: then the panels are merely slower to read)
    };
    for (p, panel) in packed[start..start + len].chunks_exact_mut(kc * NR).enumerate() {
        let j0 = p * NR;
        let width = NR.min(n - j0);
        if rsb == 1 {
            // B is a transpose: its columns are contiguous, so move 16×16 blocks through
            // registers (which also write the zeros past B's last column).
            for half in 0..2 {
                let first = j0 + 16 * half;
                let columns = (n.max(first) - first).min(16);
                for kk0 in (0..kc).step_by(16) {
                    let depth = 16.min(kc - kk0);
                    // SAFETY: the numbers read are B's (kk, j) for kk < kc, j < n, at kk + j·csb,
                    // within `b` by the product's checks; the 16-number rows written from
                    // `(kk0 + s)·NR + 16·half` lie in the panel; AVX-512F is present.
                    unsafe {
                        let from = b.as_ptr().add(first * csb + kk0);
                        transpose_block(from, csb, columns, depth, panel.as_mut_ptr().add(kk0 * NR + 16 * half), NR)
                    };
                }
            }
            continue;
        }
        if csb == 1 {
            // B's rows are contiguous: each row of the panel is two masked vector moves (a call
            // to `memcpy` for 128 bytes costs more than the copy), zeros past B's last column.
            let halves = [width.min(16), width.saturating_sub(16)];
            for (kk, row) in panel.chunks_exact_mut(NR).enumerate() {
                let from = &b[kk * rsb + j0..][..width];
                for (half, &count) in halves.iter().enumerate() {
                    // SAFETY: `from` holds `count` numbers from 16·half, `row` 16 from there;
                    // AVX-512F is present wherever this module's product runs.
                    unsafe {
                        copy_padded(from.as_ptr().wrapping_add(16 * half), count, row.as_mut_ptr().add(16 * half), 16)
                    };
                }
            }
            continue;
        }
        if width < NR {
            panel.chunks_exact_mut(NR).for_each(|row| row[width..].fill(0.0));
        }
        // Read down each column of B.
        for j in 0..width {
            let column = &b[(j0 + j) * csb..];
            for kk in 0..kc {
                panel[kk * NR + j] = column[kk * rsb];
            }
        }
    }
    start
}

/// `to`'s first `depth` rows of 16 numbers, `to_row` apart, ← the transpose of the `columns` ×
/// `depth` block at `from` (rows `from_row` apart), zeros in place of columns past `columns`.
///
/// SAFETY: `from` has `depth` numbers in each of `columns` rows to read, `to` 16 in each of
/// `depth` rows to write; `columns`, `depth` ≤ 16; AVX-512F is present.
#[target_feature(enable = "avx512f")]
unsafe fn transpose_block(
    from: *const f32,
    from_row: usize,
    columns: usize,
    depth: usize,
    to: *mut f32,
    to_row: usize,
) {
    let mask = lanes(depth);
    let mut r: [__m512; 16] = std::array::from_fn(|i| {
        if i < columns {
            _mm512_maskz_loadu_ps(mask, from.add(i * from_row))
        } else {
            _mm512_setzero_ps()
        }
    });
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

/// Pack `rows` rows of A (from `a`, `kc` columns) into tiles of MR rows, each kc×MR with the MR
/// numbers of one column together, the last tile padded with zeros. Compiled for AVX-512F, so that
/// each column's vector move inlines.
#[target_feature(enable = "avx512f")]
fn pack_a(a: &[f32], rows: usize, kc: usize, rsa: usize, csa: usize, packed: &mut Vec<f32>) {
    let tiles = rows.div_ceil(MR);
    packed.resize(packed.len().max(tiles * kc * MR), 0.0);
    for (t, tile) in packed[..tiles * kc * MR].chunks_exact_mut(kc * MR).enumerate() {
        let r0 = t * MR;
        let height = MR.min(rows - r0);
        for (kk, column) in tile.chunks_exact_mut(MR).enumerate() {
            if rsa == 1 {
                let from = &a[r0 + kk * csa..][..height];
                // SAFETY: `from` holds `height` ≤ MR numbers and `column` MR; AVX-512F is
                // present wherever this module's product runs.
                unsafe { copy_padded(from.as_ptr(), height, column.as_mut_ptr(), MR) };
            } else {
                for (i, v) in column.iter_mut().enumerate() {
                    *v = if i < height { a[(r0 + i) * rsa + kk * csa] } else { 0.0 };
                }
            }
        }
    }
}

/// Bits for the first `count` of a vector's 16 lanes.
fn lanes(count: usize) -> u16 {
    if count >= 16 {
        u16::MAX
    } else {
        ((1u32 << count) - 1) as u16
    }
}

/// `to[..len] ← from[..count]` followed by zeros, for `count` ≤ `len` ≤ 16, in a masked vector
/// move (a call to `memcpy` for a few dozen bytes costs more than the copy).
///
/// SAFETY: `from` has `count` numbers to read and `to` `len` to write; AVX-512F is present.
#[target_feature(enable = "avx512f")]
unsafe fn copy_padded(from: *const f32, count: usize, to: *mut f32, len: usize) {
    _mm512_mask_storeu_ps(to, lanes(len), _mm512_maskz_loadu_ps(lanes(count), from));
}

/// One `height`×`width` tile of C (`height` ≤ R ≤ MR, `width` ≤ NR): `kc` steps, step s
/// multiplying A's numbers `a + i·a_row + s·a_step` (i < R) with the NR numbers at `b + s·b_row`
/// (a packed panel's row, zeros past `width`; where `MASKED`, only the `width` numbers there are
/// read, B's own). The tile continues the chains in C when `continues`, else starts them from
/// zero. Rows of A past `height` repeat the last row, so every read stays where A's rows are; R
/// is a constant, so a short tile (a product of one row, the last rows of a product) does only
/// its own rows' work.
///
/// SAFETY: the caller guarantees those reads and the writes of `height` rows of `width` numbers,
/// `ldc` apart, from `c`, and that AVX-512F is present.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn tile<const R: usize, const MASKED: bool>(
    kc: usize,
    a: *const f32,
    a_row: usize,
    a_step: usize,
    b: *const f32,
    b_row: usize,
    c: *mut f32,
    ldc: usize,
    height: usize,
    width: usize,
    continues: bool,
) {
    let row: [usize; R] = std::array::from_fn(|i| i.min(height - 1) * a_row);
    let masks = [lanes(width), lanes(width.saturating_sub(16))];
    // Ask for C's lines now, so that the stores after the loop find them in cache: a C that was
    // not written lately (an output buffer, a gradient) would otherwise stall the tile's end on
    // its misses, one after the other. (A prefetch never faults; the second address may lie past
    // a narrow tile's row, so it is only computed, not dereferenced.)
    for i in 0..height {
        let row = c.add(i * ldc);
        for column in [0, 16, width - 1] {
            _mm_prefetch::<_MM_HINT_T0>(row.wrapping_add(column).cast());
        }
    }
    let mut acc = [[_mm512_setzero_ps(); 2]; R];
    if continues {
        for (i, acc) in acc.iter_mut().enumerate().take(height) {
            for (half, (sum, &mask)) in acc.iter_mut().zip(&masks).enumerate() {
                *sum = _mm512_maskz_loadu_ps(mask, c.add(i * ldc + 16 * half));
            }
        }
    }
    let (mut a, mut b) = (a, b);
    for _ in 0..kc {
        // A packed panel's rows are whole vectors (a last, narrower one's padded with zeros); a
        // narrower one read in place ends where B's row does (a masked load costs an
        // arithmetic port here).
        let (b0, b1) = if MASKED {
            (_mm512_maskz_loadu_ps(masks[0], b), _mm512_maskz_loadu_ps(masks[1], b.add(16)))
        } else {
            (_mm512_loadu_ps(b), _mm512_loadu_ps(b.add(16)))
        };
        // Unrolled by the compiler: R is a constant, and the accumulators stay in registers.
        for (i, acc) in acc.iter_mut().enumerate() {
            let ai = _mm512_set1_ps(*a.add(row[i]));
            acc[0] = _mm512_fmadd_ps(ai, b0, acc[0]);
            acc[1] = _mm512_fmadd_ps(ai, b1, acc[1]);
        }
        a = a.add(a_step);
        b = b.add(b_row);
    }
    for (i, acc) in acc.iter().enumerate().take(height) {
        for (half, (&sum, &mask)) in acc.iter().zip(&masks).enumerate() {
            _mm512_mask_storeu_ps(c.add(i * ldc + 16 * half), mask, sum);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A·B by the definition, in f64, for A and B read through their strides.
    #[allow(clippy::too_many_arguments)]
    fn reference(
        m: usize,
        k: usize,
        n: usize,
        a: &[f32],
        rsa: usize,
        csa: usize,
        b: &[f32],
        rsb: usize,
        csb: usize,
    ) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|p| a[i * rsa + p * csa] as f64 * b[p * rsb + j * csb] as f64).sum();
            }
        }
        c
    }

    fn numbers(len: usize, seed: u64) -> Vec<f32> {
        let mut state = seed;
        (0..len)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
            })
            .collect()
    }

    fn ours(m: usize, k: usize, n: usize, a: &[f32], s: [usize; 4], b: &[f32]) -> Vec<f32> {
        let mut c = vec![MaybeUninit::new(f32::NAN); m * n];
        let s = s.map(|v| v as isize);
        product(m, k, n, a, s[0], s[1], b, s[2], s[3], &mut c);
        c.into_iter().map(|v| unsafe { v.assume_init() }).collect()
    }

    #[test]
    fn the_tile_computes_a_b_for_every_layout_edge_and_depth() {
        assert!(
            available(),
            "this machine has no AVX-512: the backend uses matrixmultiply here, and this test of the AVX-512 product cannot run"
        );
        // Shapes off the tile's edges on every side, depths past one pass (KC), and the
        // network's own; each with A and B row-major or transposed.
        for &(m, k, n) in &[
            (1, 1, 1),
            (13, 7, 33),
            (256, 300, 300),
            (100, 700, 17),
            (30, 0, 5),
            (97, 321, 64),
            (97, 321, 1),
            (256, 300, 6),
            (40, 37, 16),
            (33, 20, 15),
        ] {
            for (at, bt) in [(false, false), (true, false), (false, true), (true, true)] {
                let a = numbers(m * k, 1 + m as u64);
                let b = numbers(k * n, 2 + n as u64);
                let sa = if at { [1, m] } else { [k, 1] };
                let sb = if bt { [1, k] } else { [n, 1] };
                let got = ours(m, k, n, &a, [sa[0], sa[1], sb[0], sb[1]], &b);
                let want = reference(m, k, n, &a, sa[0], sa[1], &b, sb[0], sb[1]);
                for (i, (&g, &w)) in got.iter().zip(&want).enumerate() {
                    assert!(
                        (g as f64 - w).abs() <= 1e-5 * (1.0 + k as f64).sqrt() * (1.0 + w.abs()),
                        "{m}×{k}×{n} (A transposed {at}, B transposed {bt}): C[{i}] = {g}, want {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn narrow_products_computed_as_their_transpose_equal_the_direct_tiles_bit_for_bit() {
        assert!(available(), "this machine has no AVX-512: the AVX-512 product cannot be tested here");
        // Heads' weight gradients xᵀ·dz (one, six and fifteen columns), and a depth past one pass.
        for &(m, k, n) in &[(300, 256, 1), (300, 256, 6), (128, 300, 15), (45, 600, 16)] {
            let (a, b) = (numbers(m * k, 7 + n as u64), numbers(k * n, 8));
            let swapped = ours(m, k, n, &a, [1, m, n, 1], &b);
            let mut direct = vec![f32::NAN; m * n];
            blocked(m, k, n, &a, 1, m, &b, n, 1, direct.as_mut_ptr());
            assert!(swapped.iter().zip(&direct).all(|(x, y)| x.to_bits() == y.to_bits()), "{m}×{k}×{n}");
        }
    }

    #[test]
    fn b_packs_as_read_one_number_at_a_time_into_panels_on_cache_lines() {
        assert!(available(), "this machine has no AVX-512: the AVX-512 packing cannot be tested here");
        // Panels full and partial, depths off the 16-number blocks; B transposed (packed through
        // registers) and row-major (copied by rows), its rows or columns apart by more than kc
        // or n.
        for &(kc, n) in &[(256, 300), (37, 45), (16, 32), (5, 3)] {
            for transposed in [true, false] {
                let (rsb, csb) = if transposed { (1, kc + 3) } else { (n + 3, 1) };
                let b = numbers(kc * n * 2 + 3 * kc.max(n), 9);
                // Left over from a larger product, as the thread's buffer is: every number must
                // be written, the padding's zeros included.
                let mut packed = vec![f32::NAN; 16 * 300 * NR];
                // SAFETY: AVX-512F is present (asserted above).
                let start = unsafe { pack_b(&b, kc, n, rsb, csb, &mut packed) };
                assert_eq!(packed[start..].as_ptr() as usize % 64, 0, "the panels start a cache line");
                for (p, panel) in packed[start..].chunks_exact(kc * NR).take(n.div_ceil(NR)).enumerate() {
                    for kk in 0..kc {
                        for jj in 0..NR {
                            let j = p * NR + jj;
                            let want = if j < n { b[kk * rsb + j * csb] } else { 0.0 };
                            assert_eq!(
                                panel[kk * NR + jj],
                                want,
                                "kc {kc}, n {n}, transposed {transposed}: B[{kk}][{j}]"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn rows_computed_apart_equal_the_whole_product_bit_for_bit() {
        assert!(available(), "this machine has no AVX-512: the AVX-512 product cannot be tested here");
        // Tiles, and a head's dot products (one column).
        for (m, k, n) in [(61, 300, 45), (70, 300, 1)] {
            let (a, b) = (numbers(m * k, 5), numbers(k * n, 6));
            let whole = ours(m, k, n, &a, [k, 1, n, 1], &b);
            // Any cut, even one inside a tile, as the two-core split makes.
            for cut in [1, 12, 30, 47] {
                let top = ours(cut, k, n, &a, [k, 1, n, 1], &b);
                let bottom = ours(m - cut, k, n, &a[cut * k..], [k, 1, n, 1], &b);
                let parts: Vec<f32> = top.into_iter().chain(bottom).collect();
                assert!(
                    whole.iter().zip(&parts).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{m}×{k}×{n}: cut at row {cut}"
                );
            }
        }
    }
}
