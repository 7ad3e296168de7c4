//! The tile's products against the definition, in every shape and stride the network makes.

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

fn ours<I: Isa>(m: usize, k: usize, n: usize, a: &[f32], s: [usize; 4], b: &[f32]) -> Vec<f32> {
    let mut c = vec![MaybeUninit::new(f32::NAN); m * n];
    let a = Strided { data: a, rows: m, cols: k, row_stride: s[0], col_stride: s[1] };
    let b = Strided { data: b, rows: k, cols: n, row_stride: s[2], col_stride: s[3] };
    product::<I>(a, b, &mut c);
    c.into_iter().map(|v| unsafe { v.assume_init() }).collect()
}

/// Runs a check on the tile of each set of instructions this machine has (`avx512`, then
/// `avx2`), saying which it lacks; fails where it has neither, as no tile can be tested there.
fn on_each_tile(avx512: fn(), avx2: fn()) {
    let mut ran = 0;
    for (present, name, check) in [(Avx512::present(), Avx512::NAME, avx512), (Avx2::present(), Avx2::NAME, avx2)] {
        if present {
            check();
            ran += 1;
        } else {
            eprintln!("the {name} tile is not tested here: this machine lacks {name}");
        }
    }
    assert!(ran > 0, "this machine has neither AVX-512 nor AVX2 with FMA: the backend uses matrixmultiply here");
}

#[test]
fn the_peak_chains_make_every_multiply_add() {
    on_each_tile(peak_chains::<Avx512>, peak_chains::<Avx2>);
}

/// What [`chains`] times must be all its multiply-adds, each chain the scalar one's numbers.
fn peak_chains<I: Isa>() {
    let (b, c) = (1.0 - 1.0 / (1 << 20) as f32, 1.0 / (1 << 24) as f32);
    for steps in [0, 1, 1000, 4097] {
        // SAFETY: `on_each_tile` runs this only where the machine has `I`.
        let got = unsafe { I::chains(steps, 0.5) };
        for (i, &sum) in got.iter().enumerate() {
            let x = (0..steps).fold(0.5 + i as f32 / 1024.0, |x, _| x.mul_add(b, c));
            assert_eq!(sum, I::LANES as f32 * x, "{}: chain {i} after {steps} steps", I::NAME);
        }
    }
    let peak = fma_peak::<I>();
    assert!(peak.is_finite() && peak > 0.0, "{}: a peak of {peak} FLOP/s", I::NAME);
}

#[test]
fn the_tile_computes_a_b_for_every_layout_edge_and_depth() {
    on_each_tile(layouts::<Avx512>, layouts::<Avx2>);
}

fn layouts<I: Isa>() {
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
        // Last tiles of five and of two rows in AVX2's six and AVX-512's twelve.
        (17, 29, 300),
        (14, 300, 29),
    ] {
        for (at, bt) in [(false, false), (true, false), (false, true), (true, true)] {
            let a = numbers(m * k, 1 + m as u64);
            let b = numbers(k * n, 2 + n as u64);
            let sa = if at { [1, m] } else { [k, 1] };
            let sb = if bt { [1, k] } else { [n, 1] };
            let got = ours::<I>(m, k, n, &a, [sa[0], sa[1], sb[0], sb[1]], &b);
            let want = reference(m, k, n, &a, sa[0], sa[1], &b, sb[0], sb[1]);
            for (i, (&g, &w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g as f64 - w).abs() <= 1e-5 * (1.0 + k as f64).sqrt() * (1.0 + w.abs()),
                    "{}, {m}×{k}×{n} (A transposed {at}, B transposed {bt}): C[{i}] = {g}, want {w}",
                    I::NAME
                );
            }
        }
    }
}

#[test]
fn narrow_products_computed_as_their_transpose_equal_the_direct_tiles_bit_for_bit() {
    on_each_tile(narrow_as_transpose::<Avx512>, narrow_as_transpose::<Avx2>);
}

fn narrow_as_transpose<I: Isa>() {
    // Heads' weight gradients xᵀ·dz (one, six and fifteen columns), and a depth past one pass.
    for &(m, k, n) in &[(300, 256, 1), (300, 256, 6), (128, 300, 15), (45, 600, 16)] {
        let (a, b) = (numbers(m * k, 7 + n as u64), numbers(k * n, 8));
        let swapped = ours::<I>(m, k, n, &a, [1, m, n, 1], &b);
        let mut direct = vec![f32::NAN; m * n];
        let operands = Operands { m, k, n, a: &a, rsa: 1, csa: m, b: &b, rsb: n, csb: 1 };
        // SAFETY: the operands are A and B whole; C holds m·n numbers; the machine has `I`.
        unsafe { blocked::<I>(&operands, direct.as_mut_ptr()) };
        assert!(swapped.iter().zip(&direct).all(|(x, y)| x.to_bits() == y.to_bits()), "{}, {m}×{k}×{n}", I::NAME);
    }
}

#[test]
fn outer_products_equal_the_tile_of_one_step_bit_for_bit() {
    on_each_tile(outer_as_tile::<Avx512>, outer_as_tile::<Avx2>);
}

fn outer_as_tile<I: Isa>() {
    // A head's input gradient dy·wᵀ (256×1×300), rows past the tile's edges, rows that end
    // inside a vector, and a B read through a stride; zeros of both signs in A and B, whose
    // products from zero must keep the tile's signs.
    for &(m, n, csb) in &[(256, 300, 1), (13, 33, 1), (7, 17, 3), (2, 300, 2)] {
        let mut a = numbers(m, 9 + n as u64);
        let mut b = numbers(n * csb, 10);
        (a[0], a[m - 1], b[0], b[csb]) = (-0.0, 0.0, 0.0, -0.0);
        let got = ours::<I>(m, 1, n, &a, [1, 1, n * csb, csb], &b);
        let mut tile = vec![f32::NAN; m * n];
        let operands = Operands { m, k: 1, n, a: &a, rsa: 1, csa: 1, b: &b, rsb: n * csb, csb };
        // SAFETY: the operands are A and B whole; C holds m·n numbers; the machine has `I`.
        unsafe { blocked::<I>(&operands, tile.as_mut_ptr()) };
        assert!(got.iter().zip(&tile).all(|(x, y)| x.to_bits() == y.to_bits()), "{}, {m}×1×{n}", I::NAME);
        assert_eq!(got[0].to_bits(), (-0.0f32).mul_add(b[0], 0.0).to_bits(), "{}: a signed zero's product", I::NAME);
    }
}

#[test]
fn b_packs_as_read_one_number_at_a_time_into_panels_on_cache_lines() {
    on_each_tile(packing::<Avx512>, packing::<Avx2>);
}

fn packing<I: Isa>() {
    let nr = 2 * I::LANES;
    // Panels full and partial, depths off the 16-number blocks; B transposed (packed through
    // registers) and row-major (copied by rows), its rows or columns apart by more than kc
    // or n.
    for &(kc, n) in &[(256, 300), (37, 45), (16, 32), (7, 40), (5, 3)] {
        for transposed in [true, false] {
            let (rsb, csb) = if transposed { (1, kc + 3) } else { (n + 3, 1) };
            let b = numbers(kc * n * 2 + 3 * kc.max(n), 9);
            // Left over from a larger product, as the thread's buffer is: every number must
            // be written, the padding's zeros included.
            let mut packed = vec![f32::NAN; 16 * 300 * nr];
            // SAFETY: the machine has `I`.
            let start = unsafe { pack_b::<I>(&b, kc, n, rsb, csb, &mut packed) };
            assert_eq!(packed[start..].as_ptr() as usize % 64, 0, "the panels start a cache line");
            for (p, panel) in packed[start..].chunks_exact(kc * nr).take(n.div_ceil(nr)).enumerate() {
                for kk in 0..kc {
                    for jj in 0..nr {
                        let j = p * nr + jj;
                        let want = if j < n { b[kk * rsb + j * csb] } else { 0.0 };
                        assert_eq!(
                            panel[kk * nr + jj],
                            want,
                            "{}, kc {kc}, n {n}, transposed {transposed}: B[{kk}][{j}]",
                            I::NAME
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn rows_computed_apart_equal_the_whole_product_bit_for_bit() {
    on_each_tile(rows_apart::<Avx512>, rows_apart::<Avx2>);
}

fn rows_apart<I: Isa>() {
    // Tiles, and a head's dot products (one column).
    for (m, k, n) in [(61, 300, 45), (70, 300, 1)] {
        let (a, b) = (numbers(m * k, 5), numbers(k * n, 6));
        let whole = ours::<I>(m, k, n, &a, [k, 1, n, 1], &b);
        // Any cut, even one inside a tile, as the two-core split makes.
        for cut in [1, 12, 30, 47] {
            let top = ours::<I>(cut, k, n, &a, [k, 1, n, 1], &b);
            let bottom = ours::<I>(m - cut, k, n, &a[cut * k..], [k, 1, n, 1], &b);
            let parts: Vec<f32> = top.into_iter().chain(bottom).collect();
            assert!(
                whole.iter().zip(&parts).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{}, {m}×{k}×{n}: cut at row {cut}",
                I::NAME
            );
        }
    }
}
