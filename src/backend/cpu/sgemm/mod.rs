//! The `f32` product on x86-64's vector units: a tile of MR rows by two vectors of C, so that
//! each step of the inner loop does 2·MR fused multiply-adds for two loads of B and MR broadcasts
//! of A: 12×32 in AVX-512's sixteen lanes, 6×16 in AVX2's eight ([`isa`]).
//!
//! matrixmultiply's AVX-512 tile is 16×16: sixteen multiply-adds for one load of B and sixteen
//! broadcasts, so its loop waits on loads as much as on arithmetic, and it packs every operand.
//! This tile reads A in place where its columns are contiguous and packs B into panels that start
//! on cache lines, so each vector load of B touches one line; `bench --cpu-product` measures it
//! against matrixmultiply's kernels (docs/performance-history.md has the figures).
//!
//! Narrow products (C with one to sixteen columns: the heads) would fill a few lanes of each
//! tile. One of a transposed A (a head's weight gradient) is computed as its transpose, so that
//! C's many rows fill the lanes; one of a row-major A (a head's forward pass) as dot products of
//! A's rows, read in place. A product of one step of k (a head's input gradient) is an outer
//! product, one multiply-add a number, without the tile. A transposed B is packed in square
//! blocks moved through registers.
//!
//! Each number of C is one chain of fused multiply-adds over k in order, from zero, whatever the
//! shape, tile or thread; in a head's forward pass, LANES such chains over every LANES-th step of
//! k, summed in a fixed order. Either way a product split by rows gives the same numbers as the
//! whole, and the result does not depend on where C's block falls in the tiles. The two sets of
//! instructions agree to the bit everywhere but in a head's forward pass, whose sums they split
//! into sixteen and eight chains. Machines with neither use matrixmultiply.

mod isa;

use std::arch::x86_64::*;
use std::cell::RefCell;
use std::mem::MaybeUninit;

use super::Strided;

pub(crate) use isa::{Avx2, Avx512, Isa};

/// Rows of A packed at a time, where A must be packed (its columns not contiguous): all the rows
/// of the network's products (at most 300), 300 KiB in the second-level cache.
const MC: usize = 312;

/// Products with at most this many columns take the narrow paths: as their transpose where A is
/// a transpose, as dot products where A is row-major.
const NARROW: usize = 16;

thread_local! {
    /// Each thread's packed panels of B and of A, kept between products.
    static PACKED: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    /// Each thread's scratch for a narrow product (its transposed C, or B's columns together) or
    /// an outer product (B's row).
    static TRANSPOSED: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// A product's operands as [`product`] has checked them: A (m×k) and B (k×n) read through their
/// strides, all within their slices.
#[derive(Clone, Copy)]
pub(crate) struct Operands<'a> {
    m: usize,
    k: usize,
    n: usize,
    a: &'a [f32],
    rsa: usize,
    csa: usize,
    b: &'a [f32],
    rsb: usize,
    csb: usize,
}

/// `C ← A·B` on `I`'s tile, for an m×k A and k×n B read through their strides and a row-major
/// m×n C, every number of which is written. Panics where the machine lacks `I`.
pub(super) fn product<I: Isa>(a: Strided<'_, f32>, b: Strided<'_, f32>, c: &mut [MaybeUninit<f32>]) {
    assert!(I::present(), "the {} product runs only where {} is", I::NAME, I::NAME);
    assert_eq!(a.cols, b.rows, "A's columns meet B's rows");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(c.len() >= m * n, "C holds m·n numbers");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c[..m * n].fill(MaybeUninit::new(0.0));
        return;
    }
    let reach = |x: &Strided<'_, f32>| (x.rows - 1) * x.row_stride + (x.cols - 1) * x.col_stride;
    assert!(reach(&a) < a.data.len(), "A's strides stay within A");
    assert!(reach(&b) < b.data.len(), "B's strides stay within B");
    let operands = Operands {
        m,
        k,
        n,
        a: a.data,
        rsa: a.row_stride,
        csa: a.col_stride,
        b: b.data,
        rsb: b.row_stride,
        csb: b.col_stride,
    };
    // SAFETY: the strides were checked above, C holds m·n numbers, and the machine has `I`.
    unsafe { I::product(&operands, c.as_mut_ptr().cast()) }
}

/// Independent chains of multiply-adds in [`chains`]: more than the multiply-add units hold in
/// flight (two units of four or five cycles' latency on the processors of docs/performance.md),
/// and few enough to stay in AVX2's sixteen registers with their two operands.
pub(crate) const CHAINS: usize = 12;

/// `CHAINS` vectors, chain i starting at `start + i/1024` in every lane, each `steps` times
/// `x ← x·b + c` (b = 1 − 2⁻²⁰, c = 2⁻²⁴): nothing but multiply-adds, none waiting on another's
/// result beyond its own chain's. Each chain's sum of lanes (LANES times its value, exactly).
/// Inlined into [`Isa::chains`] (compiled for `I`).
///
/// SAFETY: the machine has `I`.
#[inline(always)]
unsafe fn chains<I: Isa>(steps: usize, start: f32) -> [f32; CHAINS] {
    let (b, c) = (I::splat(1.0 - 1.0 / (1 << 20) as f32), I::splat(1.0 / (1 << 24) as f32));
    let mut x = [I::zero(); CHAINS];
    for (i, x) in x.iter_mut().enumerate() {
        *x = I::splat(start + i as f32 / 1024.0);
    }
    for _ in 0..steps {
        for x in x.iter_mut() {
            *x = I::fmadd(*x, b, c);
        }
    }
    x.map(|x| I::sum(x))
}

/// The calling thread's rate of fused multiply-adds at its best on `I`'s vectors, in FLOP/s (two
/// a lane): the fastest of five timings of [`chains`], each a few milliseconds, after one to warm
/// up. No product on this thread can go faster. Panics where the machine lacks `I`.
pub(crate) fn fma_peak<I: Isa>() -> f64 {
    assert!(I::present(), "the {} chains run only where {} is", I::NAME, I::NAME);
    let steps = 1 << 20;
    let flop = (2 * I::LANES * CHAINS * steps) as f64;
    let time = || {
        let start = std::time::Instant::now();
        // SAFETY: the machine has `I` (asserted above).
        std::hint::black_box(unsafe { I::chains(steps, std::hint::black_box(0.5)) });
        start.elapsed().as_secs_f64()
    };
    time();
    let best = (0..5).map(|_| time()).fold(f64::INFINITY, f64::min);
    flop / best.max(f64::MIN_POSITIVE)
}

/// [`product`] past its checks, inlined into [`Isa::product`] (compiled for `I`).
///
/// SAFETY: as for [`Isa::product`].
#[inline(always)]
unsafe fn checked<I: Isa>(operands: &Operands, c: *mut f32) {
    let Operands { m, k, n, a, rsa, csa, b, rsb, csb } = *operands;
    if n <= NARROW && csa == 1 && rsa != 1 {
        // A narrow C of a row-major A (a head's forward x·W): each number a dot product of a
        // row of A, read in place, with a column of B, copied together first (B is small).
        // Chosen by the layout alone, not by m, so rows computed apart take the same path.
        // (The scratch is taken out of its cell, not borrowed in a closure, so that the loops
        // stay inlined where they are compiled for `I`.)
        let mut columns = TRANSPOSED.take();
        columns.clear();
        columns.extend((0..n).flat_map(|j| (0..k).map(move |kk| b[kk * rsb + j * csb])));
        // SAFETY: A's m rows of k numbers are `rsa` apart within `a` (checked), `columns` holds
        // n·k numbers, C m·n.
        unsafe { dots::<I>(m, k, n, a.as_ptr(), rsa, columns.as_ptr(), c) };
        TRANSPOSED.set(columns);
        return;
    }
    if n <= NARROW && m >= 2 * I::LANES && rsa == 1 {
        // A narrow C of a transposed A (a head's weight gradient xᵀ·dz): C's columns would fill
        // a few lanes of each tile, so compute Cᵀ = Bᵀ·Aᵀ, whose rows are C's few columns and
        // whose B is A's contiguous columns. Each number is the same chain as in C.
        let mut t = TRANSPOSED.take();
        t.clear();
        t.reserve(n * m);
        let swapped = Operands { m: n, k, n: m, a: b, rsa: csb, csa: rsb, b: a, rsb: csa, csb: rsa };
        // SAFETY: Cᵀ's n·m numbers are all written by `blocked` before they are read.
        unsafe {
            blocked::<I>(&swapped, t.spare_capacity_mut().as_mut_ptr().cast());
            t.set_len(n * m);
        }
        for i in 0..m {
            for j in 0..n {
                *c.add(i * n + j) = t[j * m + i];
            }
        }
        TRANSPOSED.set(t);
        return;
    }
    if k == 1 {
        // An outer product (a one-output layer's input gradient, dy·wᵀ): each number is its one
        // multiply-add from zero, as in the tile, without the tile's packing and set-up, which
        // for a single step took three times as long as C's stores.
        let mut row = TRANSPOSED.take();
        row.clear();
        row.extend((0..n).map(|j| b[j * csb]));
        // SAFETY: A's m numbers are `rsa` apart within `a` (checked), B's row is `row`, and C
        // has m·n numbers at `c`.
        unsafe { outer::<I>(m, n, a, rsa, &row, c) };
        TRANSPOSED.set(row);
        return;
    }
    blocked::<I>(operands, c)
}

/// C (m×n, row-major at `c`) ← the dot products of A's rows (`rsa` apart at `a`, k numbers each)
/// with B's columns (k numbers each, one after another at `columns`): for each number, LANES
/// chains of fused multiply-adds over every LANES-th step of k, in order, then summed in a fixed
/// order, so a row's numbers do not depend on the rows beside it.
///
/// SAFETY: the caller guarantees those reads and writes, and that the machine has `I`.
#[inline(always)]
unsafe fn dots<I: Isa>(m: usize, k: usize, n: usize, a: *const f32, rsa: usize, columns: *const f32, c: *mut f32) {
    const ROWS: usize = 4;
    let (whole, tail) = (k / I::LANES, k % I::LANES);
    let tail_mask = I::mask(tail);
    for i in (0..m).step_by(ROWS) {
        let height = ROWS.min(m - i);
        // Rows past the last repeat it, so every read stays in A.
        let mut row = [a; ROWS];
        for (r, start) in row.iter_mut().enumerate() {
            *start = a.add((i + r.min(height - 1)) * rsa);
        }
        for j in 0..n {
            let column = columns.add(j * k);
            let mut acc = [I::zero(); ROWS];
            for s in 0..whole {
                let w = I::load(column.add(I::LANES * s));
                for (sum, &x) in acc.iter_mut().zip(&row) {
                    *sum = I::fmadd(I::load(x.add(I::LANES * s)), w, *sum);
                }
            }
            if tail != 0 {
                let w = I::load_masked(tail_mask, column.add(I::LANES * whole));
                for (sum, &x) in acc.iter_mut().zip(&row) {
                    *sum = I::fmadd(I::load_masked(tail_mask, x.add(I::LANES * whole)), w, *sum);
                }
            }
            for (r, sum) in acc.iter().enumerate().take(height) {
                *c.add((i + r) * n + j) = I::sum(*sum);
            }
        }
    }
}

/// C (m×n, row-major at `c`) ← A·B for a k of one: row i is A's number i (`rsa` apart at `a`)
/// times B's `row`, each number one fused multiply-add from zero, as the tile's chain of one
/// step gives it. Whole vectors are stored plainly and the row's last numbers one at a time (a
/// masked store is slow on AMD's processors).
///
/// SAFETY: the caller guarantees those reads and writes, and that the machine has `I`.
#[inline(always)]
unsafe fn outer<I: Isa>(m: usize, n: usize, a: &[f32], rsa: usize, row: &[f32], c: *mut f32) {
    let whole = n / I::LANES;
    let zero = I::zero();
    for i in 0..m {
        let x = a[i * rsa];
        let (splat, out) = (I::splat(x), c.add(i * n));
        for v in 0..whole {
            let at = v * I::LANES;
            I::store(out.add(at), I::fmadd(splat, I::load(row.as_ptr().add(at)), zero));
        }
        for (j, &y) in row.iter().enumerate().skip(whole * I::LANES) {
            *out.add(j) = x.mul_add(y, 0.0);
        }
    }
}

/// [`product`]'s blocked loops, for operands checked there, into the m×n block at `c`.
///
/// SAFETY: C has m·n numbers to write at `c`, and the machine has `I`.
#[inline(always)]
unsafe fn blocked<I: Isa>(operands: &Operands, c: *mut f32) {
    let Operands { m, k, n, a, rsa, csa, b, rsb, csb } = *operands;
    let nr = 2 * I::LANES;
    // Taken out of their cell, not borrowed in a closure, as in `checked`.
    let (mut packed_b, mut packed_a) = PACKED.take();
    let panels = n.div_ceil(nr);
    let depth = k.div_ceil(k.div_ceil(I::KC));
    for k0 in (0..k).step_by(depth) {
        let kc = depth.min(k - k0);
        let continues = k0 > 0;
        // B is packed, panel p `p · kc · NR` numbers in, even where its rows are contiguous:
        // read in place, rows 300 numbers apart straddle cache lines, so that most loads of a
        // vector would touch two. Not for
        // a few rows of A (acting, a head's weight gradient as its transpose): each number of B
        // then serves at most sixteen, and its packing would cost more than the loads it speeds
        // up; such a B's contiguous rows are read in place, `b_row` apart.
        let in_place = csb == 1 && m <= NARROW;
        let (b_block, panel_offset, b_row) = if in_place {
            (b[k0 * rsb..].as_ptr(), nr, rsb)
        } else {
            let start = pack_b::<I>(&b[k0 * rsb..], kc, n, rsb, csb, &mut packed_b);
            (packed_b[start..].as_ptr(), kc * nr, nr)
        };
        let mut i0 = 0;
        while i0 < m {
            // Rows of A with contiguous columns are read in place; others are packed first.
            // Either way tile r0's numbers start `r0 · tile_offset` in, rows `a_row` apart, steps
            // `a_step` apart.
            let (rows, a_block, tile_offset, a_row, a_step) = if csa == 1 {
                (m - i0, a[i0 * rsa + k0..].as_ptr(), rsa, rsa, 1)
            } else {
                let rows = MC.min(m - i0);
                pack_a::<I>(&a[i0 * rsa + k0 * csa..], rows, kc, rsa, csa, &mut packed_a);
                (rows, packed_a.as_ptr(), kc, 1, I::MR)
            };
            // Each panel of B stays in the first-level cache while every tile of rows passes
            // over it.
            for p in 0..panels {
                let j0 = p * nr;
                let width = nr.min(n - j0);
                // A last panel narrower than NR read in place ends where B's rows do.
                let masked = in_place && width < nr;
                for r0 in (0..rows).step_by(I::MR) {
                    let height = I::MR.min(rows - r0);
                    // SAFETY: the tile reads `kc` steps of A's rows i0 + r0 … (in A, or in its
                    // packing) and of the panel's NR columns (in its packing) or `width` (in B),
                    // and writes `height` rows of `width` numbers of C from row i0 + r0, column
                    // j0, all within the m×n block.
                    let tile = Tile {
                        kc,
                        a: a_block.add(r0 * tile_offset),
                        a_row,
                        a_step,
                        b: b_block.add(p * panel_offset),
                        b_row,
                        c: c.add((i0 + r0) * n + j0),
                        ldc: n,
                        height,
                        width,
                        continues,
                    };
                    if masked {
                        tile.run::<I, true>()
                    } else {
                        tile.run::<I, false>()
                    }
                }
            }
            i0 += rows;
        }
    }
    PACKED.set((packed_b, packed_a));
}

/// Pack `kc` rows of B (from `b`) into panels of NR = 2·LANES columns, each kc×NR row-major, the
/// last one padded with zeros, from the returned position of `packed`, which starts a cache line.
/// `packed` is never shrunk: every number a panel holds is written here. Inlined where the
/// product is compiled for `I`, so that the vector moves of each row inline (called one by one,
/// they took 9 % of a real run's samples).
///
/// SAFETY: the machine has `I`.
#[inline(always)]
unsafe fn pack_b<I: Isa>(b: &[f32], kc: usize, n: usize, rsb: usize, csb: usize, packed: &mut Vec<f32>) -> usize {
    let (lanes, nr) = (I::LANES, 2 * I::LANES);
    let len = n.div_ceil(nr) * kc * nr;
    // At most fifteen numbers before the first whole 64-byte line. Never shrunk, so that
    // products of other sizes between two of this one do not fill it again.
    packed.resize(packed.len().max(len + 15), 0.0);
    let start = match packed.as_ptr().align_offset(64) {
        start @ 0..=15 => start,
        _ => 0, // (allowed to be unknown: then the panels are merely slower to read)
    };
    if csb == 1 && rsb != 1 {
        // B's rows are contiguous: read them one after another, each row a panel's width at a
        // time into every panel, two vector moves each, zeros past B's last column. (Panel after
        // panel, each read a line or two of every row, a column of lines 1,200 bytes apart for
        // a 300-wide B; a B written lately by the other core, or not at all lately, then paid a
        // miss at each line, where one row after another is one stream.)
        let panels = n.div_ceil(nr);
        let to = packed[start..start + len].as_mut_ptr();
        for kk in 0..kc {
            let from = b[kk * rsb..][..n].as_ptr();
            for p in 0..panels {
                let j0 = p * nr;
                let width = nr.min(n - j0);
                for (half, count) in [width.min(lanes), width.saturating_sub(lanes)].into_iter().enumerate() {
                    // SAFETY: B's row kk holds `width` numbers from j0, of which `count` from
                    // j0 + LANES·half; row kk of panel p holds NR numbers, LANES from there.
                    copy_padded::<I>(
                        from.add(j0).wrapping_add(lanes * half),
                        count,
                        to.add(p * kc * nr + kk * nr + lanes * half),
                        lanes,
                        lanes,
                    )
                }
            }
        }
        return start;
    }
    for (p, panel) in packed[start..start + len].chunks_exact_mut(kc * nr).enumerate() {
        let j0 = p * nr;
        let width = nr.min(n - j0);
        if rsb == 1 {
            // B is a transpose: its columns are contiguous, so move square blocks through
            // registers (which also write the zeros past B's last column).
            for half in 0..2 {
                let first = j0 + lanes * half;
                let columns = (n.max(first) - first).min(lanes);
                for kk0 in (0..kc).step_by(lanes) {
                    // SAFETY: the numbers read are B's (kk, j) for kk < kc, j < n, at kk + j·csb,
                    // within `b` by the product's checks; the LANES-number rows written from
                    // `(kk0 + s)·NR + LANES·half` lie in the panel.
                    let from = b.as_ptr().add(first * csb + kk0);
                    let to = panel.as_mut_ptr().add(kk0 * nr + lanes * half);
                    I::transpose_block(from, csb, columns, lanes.min(kc - kk0), to, nr)
                }
            }
            continue;
        }
        if width < nr {
            panel.chunks_exact_mut(nr).for_each(|row| row[width..].fill(0.0));
        }
        // Read down each column of B.
        for j in 0..width {
            let column = &b[(j0 + j) * csb..];
            for kk in 0..kc {
                panel[kk * nr + j] = column[kk * rsb];
            }
        }
    }
    start
}

/// Pack `rows` rows of A (from `a`, `kc` columns) into tiles of MR rows, each kc×MR with the MR
/// numbers of one column together, the last tile padded with zeros. Inlined where the product is
/// compiled for `I`, so that each column's vector move inlines.
///
/// SAFETY: the machine has `I`.
#[inline(always)]
unsafe fn pack_a<I: Isa>(a: &[f32], rows: usize, kc: usize, rsa: usize, csa: usize, packed: &mut Vec<f32>) {
    let mr = I::MR;
    let tiles = rows.div_ceil(mr);
    let len = tiles * kc * mr;
    packed.resize(packed.len().max(len), 0.0);
    if rsa == 1 {
        // A is a transpose: each tile's column is MR contiguous numbers of A, one vector move. A
        // whole vector is stored where the packing has room for it, its numbers past MR written
        // over by the next column.
        let to = packed.as_mut_ptr();
        for t in 0..tiles {
            let r0 = t * mr;
            let height = mr.min(rows - r0);
            for kk in 0..kc {
                let at = (t * kc + kk) * mr;
                let from = a[r0 + kk * csa..][..height].as_ptr();
                // SAFETY: `from` holds `height` ≤ MR numbers; the packing holds `len − at` ≥ MR
                // (MR ≤ LANES) from `at`.
                copy_padded::<I>(from, height, to.add(at), mr, len - at);
            }
        }
        return;
    }
    for (t, tile) in packed[..len].chunks_exact_mut(kc * mr).enumerate() {
        let r0 = t * mr;
        let height = mr.min(rows - r0);
        for (kk, column) in tile.chunks_exact_mut(mr).enumerate() {
            for (i, v) in column.iter_mut().enumerate() {
                *v = if i < height { a[(r0 + i) * rsa + kk * csa] } else { 0.0 };
            }
        }
    }
}

/// `to[..len] ← from[..count]` followed by zeros, for `count` ≤ `len` ≤ LANES, in one vector move
/// (a call to `memcpy` for a few dozen bytes costs more than the copy). Where `room` ≥ LANES
/// numbers may be written at `to`, a whole vector is (those past `len` zeros, to be written over
/// or left as padding): a masked store costs tens of cycles on AMD's processors, a masked load
/// does not.
///
/// SAFETY: `from` has `count` numbers to read and `to` `room` ≥ `len` to write; the machine has
/// `I`.
#[inline(always)]
unsafe fn copy_padded<I: Isa>(from: *const f32, count: usize, to: *mut f32, len: usize, room: usize) {
    // A masked load costs more than a plain one on AMD's processors: whole vectors load plainly.
    let v = if count >= I::LANES { I::load(from) } else { I::load_masked(I::mask(count), from) };
    if room >= I::LANES {
        I::store(to, v)
    } else {
        I::store_masked(to, I::mask(len), v)
    }
}

/// One `height`×`width` tile of C (`height` ≤ MR, `width` ≤ NR = 2·LANES): `kc` steps, step s
/// multiplying A's numbers `a + i·a_row + s·a_step` (i < height) with the NR numbers at
/// `b + s·b_row` (a packed panel's row, zeros past `width`; or, read in place, only the `width`
/// numbers there, B's own). The tile continues the chains in C when `continues`, else starts them
/// from zero.
#[derive(Clone, Copy)]
struct Tile {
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
}

impl Tile {
    /// The tile, on the loop for its height (so a short tile, a product of one row or the last
    /// rows of a product, does only its own rows' work) and its width (a last panel of at most
    /// one vector, as the 300 columns' last 12 in AVX-512's 32, on one vector a row, not two);
    /// `MASKED` where B is read in place and ends inside the panel.
    ///
    /// SAFETY: the caller guarantees the tile's reads and its writes of `height` rows of `width`
    /// numbers, `ldc` apart, from `c`, and that the machine has `I`.
    #[inline(always)]
    unsafe fn run<I: Isa, const MASKED: bool>(&self) {
        if self.width <= I::LANES {
            self.of_height::<I, MASKED, 1>()
        } else {
            self.of_height::<I, MASKED, 2>()
        }
    }

    /// [`Tile::run`] for HALVES vectors a row.
    ///
    /// SAFETY: as for [`Tile::run`], with `width` ≤ HALVES · LANES.
    #[inline(always)]
    unsafe fn of_height<I: Isa, const MASKED: bool, const HALVES: usize>(&self) {
        // Heights past MR never come; their arms are left out where MR is smaller.
        match self.height {
            1 => self.rows::<I, 1, MASKED, HALVES>(),
            2 => self.rows::<I, 2, MASKED, HALVES>(),
            3 | 4 => self.rows::<I, 4, MASKED, HALVES>(),
            5 | 6 if I::MR >= 6 => self.rows::<I, 6, MASKED, HALVES>(),
            7 | 8 if I::MR >= 8 => self.rows::<I, 8, MASKED, HALVES>(),
            _ if I::MR >= 12 => self.rows::<I, 12, MASKED, HALVES>(),
            _ => unreachable!("a tile of {} rows, past {}'s {}", self.height, I::NAME, I::MR),
        }
    }

    /// The tile's loop for R ≥ `height` rows of HALVES vectors: rows of A past `height` repeat
    /// the last row, so every read stays where A's rows are; R and HALVES are constants, so that
    /// the accumulators stay in registers and the loops over rows and halves unroll.
    ///
    /// SAFETY: as for [`Tile::of_height`].
    #[inline(always)]
    unsafe fn rows<I: Isa, const R: usize, const MASKED: bool, const HALVES: usize>(&self) {
        let Tile { kc, a, a_row, a_step, b, b_row, c, ldc, height, width, continues } = *self;
        let lanes = I::LANES;
        let mut row = [0; R];
        for (i, offset) in row.iter_mut().enumerate() {
            *offset = i.min(height - 1) * a_row;
        }
        // Offsets the compiler cannot see through are read as `a + row[i]`, one register each
        // beside one address that moves a step at a time; seen through, they led it to rebuild
        // the rows' addresses at every step and, in AVX2's six-row tile, to spill an accumulator
        // (see `Isa::MR`).
        let row = if I::HIDE_ROW_OFFSETS { std::hint::black_box(row) } else { row };
        let counts = [width.min(lanes), width.saturating_sub(lanes)];
        let masks = [I::mask(counts[0]), I::mask(counts[1])];
        // Ask for C's lines now, so that the stores after the loop find them in cache: a C that
        // was not written lately (an output buffer, a gradient) would otherwise stall the tile's
        // end on its misses, one after the other. (A prefetch never faults; the last address may
        // lie past a narrow tile's row, so it is only computed, not dereferenced.)
        for i in 0..height {
            let row = c.add(i * ldc);
            for column in [0, lanes, width - 1] {
                _mm_prefetch::<_MM_HINT_T0>(row.wrapping_add(column).cast());
            }
        }
        let mut acc = [[I::zero(); HALVES]; R];
        if continues {
            for (i, acc) in acc.iter_mut().enumerate().take(height) {
                for (half, (sum, &count)) in acc.iter_mut().zip(&counts).enumerate() {
                    let at = c.add(i * ldc + lanes * half);
                    *sum = if count == lanes { I::load(at) } else { I::load_masked(masks[half], at) };
                }
            }
        }
        let (mut a, mut b) = (a, b);
        for _ in 0..kc {
            // A packed panel's rows are whole vectors (a last, narrower one's padded with zeros);
            // a narrower one read in place ends where B's row does (a masked load costs an
            // arithmetic port on some machines).
            let mut bv = [I::zero(); HALVES];
            for (half, v) in bv.iter_mut().enumerate() {
                let at = b.add(lanes * half);
                *v = if MASKED { I::load_masked(masks[half], at) } else { I::load(at) };
            }
            // Unrolled by the compiler: R and HALVES are constants, and the accumulators stay in
            // registers.
            for (i, acc) in acc.iter_mut().enumerate() {
                let ai = I::splat(*a.add(row[i]));
                for (sum, &v) in acc.iter_mut().zip(&bv) {
                    *sum = I::fmadd(ai, v, *sum);
                }
            }
            a = a.add(a_step);
            b = b.add(b_row);
        }
        // Whole vectors are stored plainly: a masked store is slow on some machines (AMD's).
        for (i, acc) in acc.iter().enumerate().take(height) {
            for (half, (&sum, &count)) in acc.iter().zip(&counts).enumerate() {
                let at = c.add(i * ldc + lanes * half);
                if count == lanes {
                    I::store(at, sum)
                } else {
                    I::store_masked(at, masks[half], sum)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
