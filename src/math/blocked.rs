//! The filter step's products over row blocks of four, with the zero structure cached between
//! calls, bit for bit equal to nalgebra's dense products (as crate::math::structured is).
//!
//! crate::math::structured skips the exact zeros of a factor one scalar at a time and rebuilds
//! its [`Pattern`](crate::math::structured::Pattern) on every call (a scan of the 169 entries of
//! Φ, two transpositions of P). Here:
//! - **A · B** with A structured ([`mul_blocks`]): column j of the product is, for each block of
//!   four rows r, Σ_k A\[r, k\] B_kj over the k whose column k of A has a non-zero *in those four
//!   rows* (one four-lane multiply and add a term, one SIMD register a block). The seed's Φ has
//!   24 such (block, k) pairs against 70 scalar non-zeros and 169 entries; I − K H has 31
//!   (a superset of its non-zeros, see below).
//! - **B · Aᵀ** with A structured ([`mul_rows_t`]): column j of the product is
//!   Σ_{k: A_jk ≠ 0} B\[:, k\] A_jk, a column update (axpy) per non-zero of A's row j.
//! - The structure of Φ is kept in a [`Plan`] and only checked on the next call (one pass of
//!   multiplications by 0/1 over Φ, no branch per entry): rebuilt only when an entry outside
//!   the cached pattern is non-zero. A pattern that is a *superset* of the non-zeros is valid:
//!   the extra terms are x · (±0) = ±0 and leave every partial sum unchanged.
//!
//! Why bit for bit: nalgebra forms C\[:, j\] = Σ_k A\[:, k\] B_kj in increasing k, one multiply
//! and one add a term, no fused multiply–add. Each lane here adds the same products in the same
//! order and leaves out only terms whose A factor is ±0. As in crate::math::structured the only
//! differences possible are the sign of an exact-zero entry and non-finite inputs (∞ · 0). The
//! callers (crate::filters::standard) run these with AVX-512F/VL or AVX enabled when the CPU
//! has it: the operations are the same IEEE multiplications and additions, several lanes at a
//! time (Rust never contracts a multiply and an add into an FMA, with or without the `fma`
//! feature that AVX-512F implies), so the bits do not depend on the instruction set; AVX-512VL
//! only lets a broadcast B_kj be a memory operand of the multiplication. tests/structured_kernels.rs checks the filter step against the dense formulas bit for
//! bit, over random structured Φ, random H and random SPD P, and with Φ's pattern changing
//! between calls.

use crate::math::real::Real;
use nalgebra::SMatrix;

/// Lanes of a row block.
pub const LANES: usize = 4;
/// Largest N the cached plans serve (8 blocks of 4); larger filters use crate::math::structured.
pub const MAX_N: usize = 32;
const MAX_BLOCKS: usize = MAX_N / LANES;

/// For each block of four rows of an N×N matrix A, the columns k (increasing) of A with a
/// non-zero in those rows.
#[derive(Debug, Clone, Copy)]
pub struct Blocks<const N: usize> {
    ks: [[u8; N]; MAX_BLOCKS],
    len: [u8; MAX_BLOCKS],
}

/// For each row j of an N×N matrix A, the columns k (increasing) with A_jk ≠ 0.
#[derive(Debug, Clone, Copy)]
pub struct Rows<const N: usize> {
    ks: [[u8; N]; N],
    len: [u8; N],
}

impl<const N: usize> Blocks<N> {
    /// No columns in any block (a placeholder; any N).
    pub fn empty() -> Self {
        Blocks { ks: [[0u8; N]; MAX_BLOCKS], len: [0u8; MAX_BLOCKS] }
    }

    /// From a predicate "A_ik may be non-zero" (row i, column k).
    #[inline]
    pub fn from_fn(nonzero: impl Fn(usize, usize) -> bool) -> Self {
        assert!(N <= MAX_N, "Blocks: at most {MAX_N} rows");
        let mut b = Blocks { ks: [[0u8; N]; MAX_BLOCKS], len: [0u8; MAX_BLOCKS] };
        for blk in 0..N.div_ceil(LANES) {
            let mut n = 0;
            for k in 0..N {
                if (blk * LANES..N.min(blk * LANES + LANES)).any(|i| nonzero(i, k)) {
                    b.ks[blk][n] = k as u8;
                    n += 1;
                }
            }
            b.len[blk] = n as u8;
        }
        b
    }

    /// Number of (block, column) pairs: the four-lane multiply–adds per column of B.
    pub fn count(&self) -> usize {
        self.len.iter().map(|&l| l as usize).sum()
    }
}

impl<const N: usize> Rows<N> {
    /// No columns in any row (a placeholder; any N).
    pub fn empty() -> Self {
        Rows { ks: [[0u8; N]; N], len: [0u8; N] }
    }

    /// From a predicate "A_jk may be non-zero" (row j, column k).
    #[inline]
    pub fn from_fn(nonzero: impl Fn(usize, usize) -> bool) -> Self {
        assert!(N <= MAX_N, "Rows: at most {MAX_N} rows");
        let mut r = Rows { ks: [[0u8; N]; N], len: [0u8; N] };
        for j in 0..N {
            let mut n = 0;
            for k in 0..N {
                if nonzero(j, k) {
                    r.ks[j][n] = k as u8;
                    n += 1;
                }
            }
            r.len[j] = n as u8;
        }
        r
    }

    /// Number of listed entries.
    pub fn count(&self) -> usize {
        self.len.iter().map(|&l| l as usize).sum()
    }
}

/// The cached zero structure of a square factor (Φ): its row blocks and rows, and the entries
/// outside the pattern (1 there, 0 inside) for the check of the next factor.
#[derive(Debug, Clone)]
pub struct Plan<T: Real, const N: usize> {
    valid: bool,
    outside: SMatrix<T, N, N>,
    /// Row blocks of the factor.
    pub blocks: Blocks<N>,
    /// Rows of the factor.
    pub rows: Rows<N>,
}

impl<T: Real, const N: usize> Default for Plan<T, N> {
    fn default() -> Self {
        Plan {
            valid: false,
            outside: SMatrix::from_element(T::one()),
            blocks: Blocks::empty(),
            rows: Rows::empty(),
        }
    }
}

impl<T: Real, const N: usize> Plan<T, N> {
    /// Make the plan serve `a`: keep it if every entry of `a` outside the cached pattern is
    /// exactly zero (the cached pattern is then a superset of `a`'s non-zeros), else rebuild it
    /// from `a`'s non-zeros (NaN counts as non-zero). Returns whether it was rebuilt.
    #[inline(always)]
    pub fn prepare(&mut self, a: &SMatrix<T, N, N>) -> bool {
        if self.valid && fits(a, &self.outside) {
            return false;
        }
        self.rebuild(a);
        true
    }

    #[inline(never)]
    fn rebuild(&mut self, a: &SMatrix<T, N, N>) {
        let nz = |i: usize, k: usize| a[(i, k)] != T::zero();
        self.blocks = Blocks::from_fn(nz);
        self.rows = Rows::from_fn(nz);
        self.outside = SMatrix::from_fn(|i, k| if nz(i, k) { T::zero() } else { T::one() });
        self.valid = true;
    }
}

/// Whether every entry of `a` where `outside` is 1 is exactly zero: Σ_k |a\[:, k\] · outside\[:, k\]|
/// per row (lane-wise, so it vectorises without reordering a sum) is zero in every row. An ∞
/// inside the pattern gives ∞ · 0 = NaN and a NaN anywhere fails the test: the plan is then
/// rebuilt, which is only slower.
#[inline(always)]
fn fits<T: Real, const N: usize>(a: &SMatrix<T, N, N>, outside: &SMatrix<T, N, N>) -> bool {
    let (a, o) = (a.as_slice(), outside.as_slice());
    let mut acc = [T::zero(); N];
    for k in 0..N {
        let (ac, oc) = (&a[k * N..k * N + N], &o[k * N..k * N + N]);
        for i in 0..N {
            acc[i] += (ac[i] * oc[i]).abs();
        }
    }
    acc.iter().all(|&v| v == T::zero())
}

/// A · B over `blocks` (a superset of A's non-zeros by row blocks); equal to `a * b`.
///
/// For C ≤ 16 (the filter's 13×13 and 13×1 products) all C columns of a row block at once: the
/// block's C four-lane accumulators stay in registers while each of its columns k of A is loaded
/// once for all of them, every B_kj broadcast from memory. Wider B goes four columns at a time.
/// Every entry of the output is written once (no zero fill first).
#[inline(always)]
pub fn mul_blocks<T: Real, const N: usize, const C: usize>(
    a: &SMatrix<T, N, N>,
    blocks: &Blocks<N>,
    b: &SMatrix<T, N, C>,
) -> SMatrix<T, N, C> {
    let mut out = std::mem::MaybeUninit::<SMatrix<T, N, C>>::uninit();
    mul_blocks_into(a, blocks, b, &mut out);
    // SAFETY: `mul_blocks_into` writes every entry.
    unsafe { out.assume_init() }
}

/// [`mul_blocks`] written into `out` (every entry; `out` may be uninitialised), so that a
/// caller keeping the product on its stack does not copy it.
#[inline(always)]
pub fn mul_blocks_into<T: Real, const N: usize, const C: usize>(
    a: &SMatrix<T, N, N>,
    blocks: &Blocks<N>,
    b: &SMatrix<T, N, C>,
    out: &mut std::mem::MaybeUninit<SMatrix<T, N, C>>,
) {
    // SMatrix<T, N, C> is N·C contiguous T, column-major (nalgebra's ArrayStorage); the row
    // blocks 0 … ⌈N/4⌉ − 1 cover every row and the column tiles every column, so every entry is
    // written below.
    let o_s = (out.as_mut_ptr() as *mut T, N * C);
    let (a_s, b_s) = (a.as_slice(), b.as_slice());
    if C <= 16 {
        for blk in 0..N / LANES {
            block_columns::<T, N, LANES, C>(a_s, b_s, o_s, blocks, blk, 0);
        }
        // The last, partial block (the match is resolved at compile time).
        match N % LANES {
            1 => block_columns::<T, N, 1, C>(a_s, b_s, o_s, blocks, N / LANES, 0),
            2 => block_columns::<T, N, 2, C>(a_s, b_s, o_s, blocks, N / LANES, 0),
            3 => block_columns::<T, N, 3, C>(a_s, b_s, o_s, blocks, N / LANES, 0),
            _ => {}
        }
        return;
    }
    let mut j0 = 0;
    while j0 + 4 <= C {
        for blk in 0..N / LANES {
            block_columns::<T, N, LANES, 4>(a_s, b_s, o_s, blocks, blk, j0);
        }
        // The last, partial block (the match is resolved at compile time).
        match N % LANES {
            1 => block_columns::<T, N, 1, 4>(a_s, b_s, o_s, blocks, N / LANES, j0),
            2 => block_columns::<T, N, 2, 4>(a_s, b_s, o_s, blocks, N / LANES, j0),
            3 => block_columns::<T, N, 3, 4>(a_s, b_s, o_s, blocks, N / LANES, j0),
            _ => {}
        }
        j0 += 4;
    }
    while j0 < C {
        for blk in 0..N / LANES {
            block_columns::<T, N, LANES, 1>(a_s, b_s, o_s, blocks, blk, j0);
        }
        // The last, partial block (the match is resolved at compile time).
        match N % LANES {
            1 => block_columns::<T, N, 1, 1>(a_s, b_s, o_s, blocks, N / LANES, j0),
            2 => block_columns::<T, N, 2, 1>(a_s, b_s, o_s, blocks, N / LANES, j0),
            3 => block_columns::<T, N, 3, 1>(a_s, b_s, o_s, blocks, N / LANES, j0),
            _ => {}
        }
        j0 += 1;
    }
}

/// Rows 4·blk … 4·blk + W − 1 of columns j0 … j0 + J − 1 of A · B (B and the output N×C
/// column-major slices).
#[inline(always)]
fn block_columns<T: Real, const N: usize, const W: usize, const J: usize>(
    a_s: &[T],
    b_s: &[T],
    o_s: (*mut T, usize),
    blocks: &Blocks<N>,
    blk: usize,
    j0: usize,
) {
    let r0 = blk * LANES;
    assert!(r0 + W <= N && (j0 + J) * N <= b_s.len() && a_s.len() == N * N && o_s.1 == b_s.len());
    let mut acc = [[T::zero(); W]; J];
    for &k in &blocks.ks[blk][..blocks.len[blk] as usize] {
        let k = k as usize;
        // SAFETY: k < N (Blocks lists columns of an N×N matrix) and the assertion above:
        // k·N + r0 + e < N·N and k + (j0 + j)·N < N·C.
        unsafe {
            let p = a_s.as_ptr().add(k * N + r0);
            let bk = b_s.as_ptr().add(k + j0 * N);
            let mut col = [T::zero(); W];
            for e in 0..W {
                col[e] = *p.add(e);
            }
            for j in 0..J {
                let c = *bk.add(j * N);
                for e in 0..W {
                    acc[j][e] += col[e] * c;
                }
            }
        }
    }
    for j in 0..J {
        // SAFETY: (j0 + j)·N + r0 + W ≤ N·C = o_s.1 (the assertion above), o_s.0 points to N·C
        // writable T (possibly uninitialised: written, never read).
        unsafe { std::ptr::copy_nonoverlapping(acc[j].as_ptr(), o_s.0.add((j0 + j) * N + r0), W) };
    }
}

/// B · Aᵀ over `rows` (a superset of A's non-zeros by rows); equal to `b * a.transpose()`.
#[inline(always)]
pub fn mul_rows_t<T: Real, const R: usize, const N: usize>(
    b: &SMatrix<T, R, N>,
    rows: &Rows<N>,
    a: &SMatrix<T, N, N>,
) -> SMatrix<T, R, N> {
    let mut out = std::mem::MaybeUninit::<SMatrix<T, R, N>>::uninit();
    // SMatrix<T, R, N> is R·N contiguous T, column-major; every column j is written below
    // before `assume_init`.
    let o_s = out.as_mut_ptr() as *mut T;
    for j in 0..N {
        let acc = row_t_column(b, rows, a, j);
        // SAFETY: j·R + R ≤ R·N entries of `out` (written, never read before).
        unsafe { std::ptr::copy_nonoverlapping(acc.as_ptr(), o_s.add(j * R), R) };
    }
    // SAFETY: every column written (above).
    unsafe { out.assume_init() }
}

/// Column j of B · Aᵀ: Σ_{k ∈ rows[j]} B\[:, k\] A_jk in increasing k, from zero.
#[inline(always)]
fn row_t_column<T: Real, const R: usize, const N: usize>(b: &SMatrix<T, R, N>, rows: &Rows<N>, a: &SMatrix<T, N, N>, j: usize) -> [T; R] {
    let (a_s, b_s) = (a.as_slice(), b.as_slice());
    assert!(j < N);
    let mut acc = [T::zero(); R];
    for &k in &rows.ks[j][..rows.len[j] as usize] {
        let k = k as usize;
        // SAFETY: j, k < N (Rows lists columns of an N×N matrix): j + k·N < N·N and
        // k·R + e < R·N.
        unsafe {
            let c = *a_s.get_unchecked(j + k * N);
            let col = b_s.as_ptr().add(k * R);
            for e in 0..R {
                acc[e] += *col.add(e) * c;
            }
        }
    }
    acc
}

/// Φ P Φᵀ with `plan` prepared for Φ; equal to `phi * p * phi.transpose()`.
#[inline(always)]
pub fn congruence_planned<T: Real, const N: usize>(phi: &SMatrix<T, N, N>, plan: &Plan<T, N>, p: &SMatrix<T, N, N>) -> SMatrix<T, N, N> {
    let phi_p = mul_blocks(phi, &plan.blocks, p);
    mul_rows_t(&phi_p, &plan.rows, phi)
}

/// P ← Φ P Φᵀ + Q in place, with `plan` prepared for Φ; equal to
/// `phi * p * phi.transpose() + q`: each entry of (Φ P) Φᵀ is summed as [`mul_rows_t`] sums
/// it and Q's entry added to the finished sum, as the matrix addition after it would. Φ P is
/// formed on the stack ([`mul_blocks_into`]), and nothing is copied: the second product is
/// stored straight into P, which it no longer reads.
#[inline(always)]
pub fn congruence_planned_add_in_place<T: Real, const N: usize>(phi: &SMatrix<T, N, N>, plan: &Plan<T, N>, p: &mut SMatrix<T, N, N>, q: &SMatrix<T, N, N>) {
    let mut phi_p = std::mem::MaybeUninit::<SMatrix<T, N, N>>::uninit();
    mul_blocks_into(phi, &plan.blocks, p, &mut phi_p);
    // SAFETY: `mul_blocks_into` wrote every entry.
    let phi_p = unsafe { phi_p.assume_init_ref() };
    let q_s = q.as_slice();
    let o_s = p.as_mut_slice();
    for j in 0..N {
        let acc = row_t_column(phi_p, &plan.rows, phi, j);
        let (oj, qj) = (&mut o_s[j * N..j * N + N], &q_s[j * N..j * N + N]);
        for e in 0..N {
            oj[e] = acc[e] + qj[e];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Oracle: nalgebra's dense products, bit for bit, and the plan's cache: a factor with a
    /// non-zero outside the cached pattern rebuilds it, one inside it (or with fewer non-zeros)
    /// does not.
    #[test]
    fn planned_products_equal_the_dense_ones_and_the_cache_follows_the_pattern() {
        let phi = SMatrix::<f64, 13, 13>::from_fn(|i, k| if (i * 5 + k * 3) % 7 < 3 { 0.0 } else { 1.0 + ((i * 13 + k) as f64).sin() });
        let p = SMatrix::<f64, 13, 13>::from_fn(|i, k| ((i + 2 * k) as f64).cos() * 1e-3);
        let mut plan = Plan::default();
        assert!(plan.prepare(&phi));
        assert_eq!(congruence_planned(&phi, &plan, &p), phi * p * phi.transpose());
        let q = SMatrix::<f64, 13, 13>::from_fn(|i, k| if i == k { 1e-6 * (i + 1) as f64 } else { 0.0 });
        let mut in_place = p;
        congruence_planned_add_in_place(&phi, &plan, &mut in_place, &q);
        assert_eq!(in_place, phi * p * phi.transpose() + q);
        assert_eq!(mul_blocks(&phi, &plan.blocks, &p), phi * p);
        let x = nalgebra::SVector::<f64, 13>::from_fn(|i, _| i as f64 - 6.5);
        assert_eq!(mul_blocks(&phi, &plan.blocks, &x), phi * x);
        assert!(!plan.prepare(&phi));
        let mut fewer = phi;
        fewer[(0, 0)] = 0.0;
        assert!(!plan.prepare(&fewer));
        assert_eq!(congruence_planned(&fewer, &plan, &p), fewer * p * fewer.transpose());
        let (i, k) = (0..13).flat_map(|i| (0..13).map(move |k| (i, k))).find(|&(i, k)| phi[(i, k)] == 0.0).unwrap();
        let mut more = phi;
        more[(i, k)] = 0.25;
        assert!(plan.prepare(&more));
        assert_eq!(congruence_planned(&more, &plan, &p), more * p * more.transpose());
        let mut nan = phi;
        nan[(i, k)] = f64::NAN;
        assert!(plan.prepare(&nan));
        assert_eq!(plan.rows.count(), phi.iter().filter(|v| **v != 0.0).count() + 1);
    }
}
