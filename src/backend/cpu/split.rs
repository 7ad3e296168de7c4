//! The two-core split: outputs written in parts by the threads that compute them, products cut
//! in two halves of rows, and several runs side by side, each half on one core through the
//! spinning helper of [`super::pair`].

use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use super::{CpuTensor, Real, Strided};
use crate::backend::Shape;

/// Elementwise updates of fewer elements than this run on one thread.
pub(super) const SPLIT_MIN_ELEMENTS: usize = 1 << 15;

/// Products below this many multiply-adds run on one thread: splitting costs more than it saves.
pub(super) const SPLIT_MIN_WORK: usize = 1 << 18;

/// `C ← A·B` with C's rows split in two halves computed on two threads when `cores` allows and
/// the product is large enough. Each half is an independent single-threaded packed GEMM, so the
/// result does not depend on the number of threads.
pub(super) fn gemm_split<F: Real>(cores: Cores, a: Strided<'_, F>, b: Strided<'_, F>, c: Parts<'_, F>) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    split_rows(cores, m, n, m * n * k, c, |first, part| {
        let a = a.rows_of(first, part.len() / n);
        part.product(a, b);
    });
}

/// Whether a product or an elementwise pass may split its rows over both cores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Cores {
    /// All on the calling thread (a run beside others, each on one core).
    One,
    /// Split over the calling thread and the helper where large enough.
    Both,
}

/// Elementwise work per element counts as this many multiply-adds when deciding to split.
pub(super) const SPLIT_ELEMENTWISE: usize = 8;

/// A tensor whose parts are first written by the threads that compute them: were one core to
/// zero the whole output first, its cache would own every line, and each write of the other core
/// would have to fetch its line from there (measured: a tenth of an update spent waiting at
/// joins). `fill` must initialise every number through [`Parts`].
pub(super) fn made_in_parts<F: Real>(shape: Shape, fill: impl FnOnce(Parts<'_, F>)) -> CpuTensor<F> {
    let n = shape.iter().product();
    let mut data = Vec::with_capacity(n);
    let written = AtomicUsize::new(0);
    fill(Parts { cells: &mut data.spare_capacity_mut()[..n], written: &written });
    assert_eq!(written.into_inner(), n, "every part of an output was computed");
    // SAFETY: `Parts`' methods are the only way to reach the cells; each initialises the whole
    // part it consumes and counts it. Parts are disjoint (split borrows, consumed when split or
    // written), so a count of n means all n cells are initialised.
    unsafe { data.set_len(n) };
    CpuTensor { data, shape }
}

/// Uninitialised numbers of an output in [`made_in_parts`], reached only by initialising all
/// of them.
pub(super) struct Parts<'a, F> {
    cells: &'a mut [MaybeUninit<F>],
    written: &'a AtomicUsize,
}

impl<'a, F: Real> Parts<'a, F> {
    pub(super) fn split_at(self, mid: usize) -> (Self, Self) {
        let (a, b) = self.cells.split_at_mut(mid);
        (Parts { cells: a, written: self.written }, Parts { cells: b, written: self.written })
    }

    pub(super) fn len(&self) -> usize {
        self.cells.len()
    }

    /// The numbers of `values`, which must yield exactly one per cell.
    pub(super) fn init_from(self, values: impl Iterator<Item = F>) -> &'a mut [F] {
        let mut count = 0;
        for (c, v) in self.cells.iter_mut().zip(values) {
            c.write(v);
            count += 1;
        }
        assert_eq!(count, self.cells.len(), "one value per cell");
        self.initialised()
    }

    /// `A·B` (see [`Real::product`]) in these `m·n` cells.
    ///
    /// Where an eighth or more of a row-major A's rows are zero (the input gradient of the critic
    /// whose value was not the smaller of the two, in the actor's loss: half the batch), only the
    /// other rows are multiplied, and C's rows of zero rows are zeros, as the product gives them
    /// (each number's chain of zero multiply-adds ends at +0 for finite B). A row's numbers do not
    /// depend on the rows beside it, so the result is the same to the bit.
    pub(super) fn product(self, a: Strided<'_, F>, b: Strided<'_, F>) -> &'a mut [F] {
        let (m, k, n) = (a.rows, a.cols, b.cols);
        assert_eq!(self.cells.len(), m * n, "the product fills its cells");
        // A row with a number other than zero is found among its first sixteen numbers, as a
        // rule, so the count costs a vector load or two per row, and nothing is gathered unless
        // rows are skipped. Only a row whose first sixteen are zero is read whole. (A ReLU's
        // output or its gradient starts with zero in every other row: a test of the first number
        // alone read half of A whole, a hundredth of the update.) The ORs run over vectors; a
        // search that stops at the first number other than zero runs one number at a time.
        let row = |i: usize| &a.data[i * a.row_stride..][..k];
        let none = |xs: &[F]| !xs.iter().fold(false, |any, &x| any | (x != F::ZERO));
        let head = k.min(16);
        let zero = |i: &usize| {
            let r = row(*i);
            none(&r[..head]) && none(&r[head..])
        };
        if !a.rows_contiguous() || k == 0 || n == 0 || super::wide(|| (0..m).filter(zero).count()) * 8 < m {
            F::product(a, b, self.cells);
            return self.initialised();
        }
        let live: Vec<usize> = super::wide(|| (0..m).filter(|i| !zero(i)).collect());
        let rows = super::tensor::rows_of(a.data, a.row_stride, k, &live);
        let mut product = Vec::with_capacity(live.len() * n);
        super::clock::rows_skipped(m, || {
            F::product(Strided::row_major(&rows, live.len(), k), b, product.spare_capacity_mut())
        });
        // SAFETY: the product wrote all of its live.len()·n numbers.
        unsafe { product.set_len(live.len() * n) };
        let mut computed = live.iter().zip(product.chunks_exact(n)).peekable();
        for (i, out) in self.cells.chunks_exact_mut(n).enumerate() {
            match computed.next_if(|(&r, _)| r == i) {
                Some((_, values)) => out.iter_mut().zip(values).for_each(|(c, &v)| _ = c.write(v)),
                None => out.fill(MaybeUninit::new(F::ZERO)),
            }
        }
        self.initialised()
    }

    pub(super) fn initialised(self) -> &'a mut [F] {
        self.written.fetch_add(self.cells.len(), Ordering::Relaxed);
        // SAFETY: every cell was initialised by the caller (above), and `MaybeUninit<F>` has
        // `F`'s layout.
        unsafe { &mut *(self.cells as *mut [MaybeUninit<F>] as *mut [F]) }
    }
}

/// Run `f(first_row, part)` on the `m` rows of `n` columns in `c` (all of them): in two parts on
/// two cores when `cores` allows and `work` (multiply-adds) is large enough, else on all rows
/// here. Each part's result must not depend on where the rows were cut: the cut follows the
/// cores' speeds ([`main_share`]).
pub(super) fn split_rows<F: Real>(
    cores: Cores,
    m: usize,
    n: usize,
    work: usize,
    c: Parts<'_, F>,
    f: impl Fn(usize, Parts<'_, F>) + Sync,
) {
    assert_eq!(c.len(), m * n, "split_rows covers its cells");
    if cores == Cores::One || in_branch() || m < 16 || work < SPLIT_MIN_WORK || crate::cores() < 2 {
        return f(0, c);
    }
    let h = cut(m, MAIN_SHARE.load(Ordering::Relaxed));
    if let Some((here, there)) = split_at_row(h, m, n, c, &f) {
        let now = MAIN_SHARE.load(Ordering::Relaxed);
        MAIN_SHARE.store(next_share(now, h, m - h, here, there), Ordering::Relaxed);
    }
}

/// The calling thread's rows of `m` at a share of `share` `SHARE_ONE`ths: to a multiple of four
/// (a height every tile has a loop of its own for), at least four on each side.
fn cut(m: usize, share: usize) -> usize {
    ((m * share + 2 * SHARE_ONE) / (4 * SHARE_ONE) * 4).clamp(4, m - 4)
}

/// [`split_rows`]'s two parts, rows `..h` here and `h..` on the helper, each timed from the moment
/// the work is handed out (so the helper's wake-up counts as its own); the times where the two
/// ran at once.
fn split_at_row<F: Real>(
    h: usize,
    m: usize,
    n: usize,
    c: Parts<'_, F>,
    f: &(impl Fn(usize, Parts<'_, F>) + Sync),
) -> Option<(Duration, Duration)> {
    assert!(h <= m, "the cut lies within the rows");
    let (top, bottom) = c.split_at(h * n);
    let bottom = std::sync::Mutex::new(Some(bottom));
    let start = Instant::now();
    let (mut here, there) = (Duration::ZERO, std::sync::Mutex::new(Duration::ZERO));
    let parallel = super::pair::join(
        || {
            f(0, top);
            here = start.elapsed();
        },
        || {
            f(h, bottom.lock().expect("one user").take().expect("the helper runs once"));
            *there.lock().expect("one user") = start.elapsed();
        },
    );
    let there = there.into_inner().expect("one user");
    (parallel && !here.is_zero() && !there.is_zero()).then_some((here, there))
}

/// Rows a split product gives the calling thread, in `SHARE_ONE`ths of its rows; the helper
/// takes the rest.
static MAIN_SHARE: AtomicUsize = AtomicUsize::new(SHARE_ONE / 2);
const SHARE_ONE: usize = 1 << 10;

/// The share of a split's rows that the calling thread now takes (a half at first).
///
/// The two halves of a product do not take the same time on a virtual machine's two cores: a
/// profile of a real run had the helper's halves take 16 % longer than the caller's, its core
/// slower or its data further, so that the caller waited at every join. Each split therefore
/// times both parts, from the moment the work is handed out (the helper's wake-up included), and
/// moves the cut an eighth of the way towards where both would have finished together. The
/// numbers are the same wherever the cut falls; only who computes which rows changes.
pub fn main_share() -> f64 {
    MAIN_SHARE.load(Ordering::Relaxed) as f64 / SHARE_ONE as f64
}

/// The share after parts of `rows_here` and `rows_there` rows took `here` and `there` at a share
/// of `now`: an eighth of the way towards the cut at which both would have finished together,
/// within a quarter and three quarters.
fn next_share(now: usize, rows_here: usize, rows_there: usize, here: Duration, there: Duration) -> usize {
    let (speed_here, speed_there) = (rows_here as f64 / here.as_secs_f64(), rows_there as f64 / there.as_secs_f64());
    let even = speed_here / (speed_here + speed_there) * SHARE_ONE as f64;
    let next = now as f64 + (even - now as f64) / 8.0;
    (next.round() as usize).clamp(SHARE_ONE / 4, SHARE_ONE * 3 / 4)
}

/// Run `f(run, chunk, cores)` on each run's `chunk`-long part of `data`, `work` multiply-adds in
/// all. Several runs are independent products and go side by side, half of them on each of two
/// cores (through the spinning helper of [`super::pair`]: a sleeping pool's wake-up costs more
/// than a small product), each unsplit ([`Cores::One`]); a single run may split its product
/// ([`Cores::Both`]). Runs whose products are small all together run here one after another, as a
/// small single product does: a hand-over to the helper costs more than they do, and far more when
/// another process keeps the helper's core busy (measured: a grid of tiny runs side by side, six
/// times slower beside another test). Each run's numbers are the same either way.
pub(super) fn per_run<F: Real>(
    data: Parts<'_, F>,
    chunk: usize,
    work: usize,
    f: impl Fn(usize, Parts<'_, F>, Cores) + Sync,
) {
    let runs = data.len() / chunk;
    if runs == 1 {
        return f(0, data, if in_branch() { Cores::One } else { Cores::Both });
    }
    let each = |first: usize, part: Parts<'_, F>| {
        let written = part.written;
        for (i, cells) in part.cells.chunks_mut(chunk).enumerate() {
            f(first + i, Parts { cells, written }, Cores::One);
        }
    };
    if work < SPLIT_MIN_WORK || in_branch() || crate::cores() < 2 {
        return each(0, data);
    }
    let half = runs.div_ceil(2);
    let (first, second) = data.split_at(half * chunk);
    let second = std::sync::Mutex::new(Some(second));
    super::pair::join(
        || each(0, first),
        || each(half, second.lock().expect("one user").take().expect("the helper runs once")),
    );
}

thread_local! {
    /// Whether this thread runs one branch of a [`fork`], the other branch on the other core:
    /// then its operations keep to this core.
    static BRANCH: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether this thread runs a branch of a [`fork`], so that its operations keep to its core.
pub(super) fn in_branch() -> bool {
    BRANCH.get()
}

/// `a()` here and `b()` on the helper at the same time, each a branch whose operations keep to
/// its own core ([`in_branch`]); both here, one after the other, inside a branch already, or where
/// the helper is busy or absent ([`super::pair::join`]). Every operation's numbers are the same
/// on one core as on two, so the results are those of `a()` then `b()`.
pub(super) fn fork<RA, RB: Send>(a: impl FnOnce() -> RA, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
    if in_branch() {
        return (a(), b());
    }
    /// Marks this thread as in a branch until dropped, also when the branch panics.
    struct Branch(bool);
    impl Branch {
        fn enter() -> Self {
            Branch(BRANCH.replace(true))
        }
    }
    impl Drop for Branch {
        fn drop(&mut self) {
            BRANCH.set(self.0);
        }
    }
    let b = std::sync::Mutex::new(Some(b));
    let from_b = std::sync::Mutex::new(None);
    let mut from_a = None;
    super::pair::join(
        || {
            let _branch = Branch::enter();
            from_a = Some(a());
        },
        || {
            let b = b.lock().expect("one user").take().expect("the second branch runs once");
            let _branch = Branch::enter();
            *from_b.lock().expect("one user") = Some(b());
        },
    );
    let from_b = from_b.into_inner().expect("one user").expect("the second branch ran");
    (from_a.expect("the first branch ran"), from_b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{self, RngKey};

    /// An m×k A and a k×n B of uniform numbers in ±½, drawn from `seed`.
    fn operands(seed: u64, m: usize, k: usize, n: usize) -> (Vec<f32>, Vec<f32>) {
        let key = RngKey::new(seed, rng::Stream::Init);
        let a = (0..m * k).map(|i| rng::uniform(key, i as u64) - 0.5).collect();
        let b = (0..k * n).map(|i| rng::uniform(key, (m * k + i) as u64) - 0.5).collect();
        (a, b)
    }

    /// Each branch of a fork runs once, keeps its operations to its own core while it runs, and
    /// hands back its result; a fork inside a branch runs both of its own here, one after the
    /// other; and a product computed inside a branch is the product outside, to the bit.
    #[test]
    fn a_fork_runs_each_branch_once_on_one_core_and_returns_both_results() {
        use std::sync::atomic::AtomicUsize;
        let (m, k, n) = (128, 300, 300);
        let (a, b) = operands(5, m, k, n);
        let product = || {
            made_in_parts([1, m, n], |c| {
                gemm_split(Cores::Both, Strided::row_major(&a, m, k), Strided::row_major(&b, k, n), c)
            })
        };
        let outside = product();
        let runs = AtomicUsize::new(0);
        let branch = |name: &'static str| {
            runs.fetch_add(1, Ordering::Relaxed);
            assert!(in_branch(), "branch {name} runs as a branch");
            let inner = fork(in_branch, in_branch);
            assert_eq!(inner, (true, true), "a fork inside a branch stays a branch");
            (name, std::thread::current().id(), product())
        };
        for _ in 0..20 {
            let ((a_name, a_thread, a_product), (b_name, _, b_product)) = fork(|| branch("a"), || branch("b"));
            assert_eq!((a_name, b_name), ("a", "b"), "each branch's own result comes back");
            assert_eq!(a_thread, std::thread::current().id(), "the first branch runs on the calling thread");
            assert!(!in_branch(), "the calling thread leaves the branch");
            for got in [&a_product, &b_product] {
                let differ = got.data.iter().zip(&outside.data).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
                assert_eq!(differ, 0, "a product inside a branch differs from the same product outside");
            }
        }
        assert_eq!(runs.into_inner(), 40, "each branch ran once a fork");
    }

    #[test]
    fn the_cut_moves_towards_the_quicker_core_and_stays_within_bounds() {
        let ms = Duration::from_millis;
        // Equal rows, the helper twice as slow: both finish together at two thirds here.
        assert_eq!(next_share(512, 128, 128, ms(1), ms(2)), 533, "an eighth of the way from 512 to 682.7");
        assert_eq!(next_share(512, 128, 128, ms(2), ms(2)), 512, "even speeds leave the cut");
        // Followed, the cut settles where both parts take the same time.
        let mut share = 512;
        for _ in 0..200 {
            let h = cut(256, share);
            let (here, there) = (ms(h as u64), ms(2 * (256 - h) as u64));
            share = next_share(share, h, 256 - h, here, there);
        }
        assert!((cut(256, share) as i64 - 171).abs() <= 4, "settles near 2/3 of 256 rows: {}", cut(256, share));
        // A core a hundred times slower still keeps a quarter of the rows.
        let mut share = 512;
        for _ in 0..200 {
            share = next_share(share, 128, 128, ms(100), ms(1));
        }
        assert_eq!(share, SHARE_ONE / 4);
        for (m, share) in [(16, 0), (16, SHARE_ONE), (256, 512), (256, 700), (300, 256)] {
            let h = cut(m, share);
            assert!(h.is_multiple_of(4) && (4..=m - 4).contains(&h), "cut {h} of {m} rows at {share}");
        }
        assert_eq!(cut(256, 512), 128);
    }

    /// Wherever the cut falls, a split product is the whole product, to the bit: the rows are
    /// only computed by another thread.
    #[test]
    fn a_product_split_at_any_cut_equals_the_whole_product_bit_for_bit() {
        let (m, k, n) = (256, 300, 300);
        let (a, b) = operands(11, m, k, n);
        let product = |first: usize, part: Parts<'_, f32>| {
            let rows = part.len() / n;
            _ = part.product(Strided::row_major(&a[first * k..], rows, k), Strided::row_major(&b, k, n));
        };
        let whole = made_in_parts([1, m, n], |c| product(0, c));
        for h in [4, 64, 100, 128, 172, 252] {
            let split = made_in_parts([1, m, n], |c| _ = split_at_row(h, m, n, c, &product));
            let differ = whole.data.iter().zip(&split.data).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
            assert_eq!(differ, 0, "cut at row {h}: {differ} numbers differ");
        }
    }

    /// The actor's loss reaches each action through one critic only, so half the rows of that
    /// critic's input gradient are zero: the product of the other rows alone must give every
    /// number the whole product gives, to the bit, the zero rows' included.
    #[test]
    fn a_product_skipping_zero_rows_equals_the_whole_product_bit_for_bit() {
        let (m, k, n) = (256, 300, 300);
        let (mut a, b) = operands(7, m, k, n);
        // Rows zero in runs and alone, one of negative zeros; the last row zero too.
        for i in (0..m).filter(|i| i % 3 == 0 || (40..90).contains(i) || *i == m - 1) {
            let zero = if i == 42 { -0.0 } else { 0.0 };
            a[i * k..(i + 1) * k].fill(zero);
        }
        // Rows that start with zeros and are not zero: one number at the end, one in the middle,
        // one among the first sixteen.
        a[k..2 * k - 1].fill(0.0);
        a[2 * k..2 * k + k / 2].fill(0.0);
        a[2 * k + k / 2 + 1..3 * k].fill(0.0);
        a[4 * k..5 * k].fill(0.0);
        a[4 * k + 11] = 0.5;
        let mut whole = vec![MaybeUninit::new(f32::NAN); m * n];
        let (sa, sb) = (Strided::row_major(&a, m, k), Strided::row_major(&b, k, n));
        f32::product(sa, sb, &mut whole);
        let whole: Vec<u32> = whole.iter().map(|v| unsafe { v.assume_init() }.to_bits()).collect();
        let skipped = made_in_parts([1, m, n], |c| _ = c.product(sa, sb));
        let skipped: Vec<u32> = skipped.data.iter().map(|v| v.to_bits()).collect();
        assert!(whole.iter().take(n).all(|&v| v == 0), "a zero row's product is +0 throughout");
        let differ = whole.iter().zip(&skipped).filter(|(w, s)| w != s).count();
        assert_eq!(differ, 0, "{differ} numbers differ from the whole product");
    }
}
