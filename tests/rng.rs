//! `auvnav::math::normal_lanes`: the lane-wise xoshiro256++ streams and their ziggurat normal
//! deviates, against independent oracles — rand_xoshiro's generator, the ziggurat's defining
//! areas rebuilt with statrs's erfc, Φ (Kolmogorov–Smirnov and χ² over equiprobable bins, the
//! tail mass beyond R), the normal's moments with their standard errors, zero correlation
//! between lanes and lags — and the determinism the Monte Carlo relies on: a stream's deviates
//! do not depend on how many lanes it is drawn with.

use auvnav::math::normal_lanes::{stream_state, NormalLanes, ZIG_F, ZIG_R, ZIG_X};
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use statrs::distribution::{ContinuousCDF, Normal};

fn reference(state: [u64; 4]) -> Xoshiro256PlusPlus {
    let mut bytes = [0u8; 32];
    for (j, w) in state.iter().enumerate() {
        bytes[8 * j..8 * j + 8].copy_from_slice(&w.to_le_bytes());
    }
    Xoshiro256PlusPlus::from_seed(bytes)
}

/// `n` deviates of each of 8 lanes (streams `first..first + 8` of `seed`), lane-major.
fn draws8(seed: u64, first: u64, n: usize) -> Vec<[f64; 8]> {
    let mut g = NormalLanes::<8>::new(seed, first);
    (0..n).map(|_| g.next_normal()).collect()
}

#[test]
fn every_lane_is_the_reference_xoshiro256plusplus() {
    let states: [[u64; 4]; 8] = std::array::from_fn(|b| stream_state(42, 100 + b as u64));
    let mut lanes = NormalLanes::<8>::from_states(&states);
    let mut refs: Vec<_> = states.iter().map(|&s| reference(s)).collect();
    for _ in 0..10_000 {
        let w = lanes.next_u64();
        for (b, r) in refs.iter_mut().enumerate() {
            assert_eq!(w[b], r.next_u64(), "lane {b}");
        }
    }
    // Distinct streams and seeds give distinct states.
    assert_ne!(stream_state(42, 100), stream_state(42, 101));
    assert_ne!(stream_state(42, 100), stream_state(43, 100));
}

#[test]
fn ziggurat_tables_are_the_equal_area_layers_of_the_normal() {
    // V = R f(R) + ∫_R^∞ exp(−x²/2) dx, the last term √(π/2) erfc(R/√2).
    let f = |x: f64| (-0.5 * x * x).exp();
    let v = ZIG_R * f(ZIG_R) + (std::f64::consts::PI / 2.0).sqrt() * statrs::function::erf::erfc(ZIG_R / 2f64.sqrt());
    assert_eq!(ZIG_X[1], ZIG_R);
    assert_eq!(ZIG_X[256], 0.0);
    // The tables were generated with V to 12 digits (0.00492867323399, 3e-12 relative).
    assert!((ZIG_X[0] * f(ZIG_R) / v - 1.0).abs() < 1e-10, "base strip");
    for i in 0..257 {
        assert!((ZIG_F[i] - f(ZIG_X[i])).abs() <= 1e-15, "f(x_{i})");
    }
    for i in 1..256 {
        // Layer i: the rectangle of width xᵢ between f(xᵢ) and f(x_{i+1}).
        let area = ZIG_X[i] * (f(ZIG_X[i + 1]) - f(ZIG_X[i]));
        assert!((area / v - 1.0).abs() < 1e-9, "layer {i}: area {area}, V {v}");
    }
}

#[test]
fn deviates_match_phi_kolmogorov_smirnov_chi2_and_tail_mass() {
    let phi = Normal::new(0.0, 1.0).unwrap();
    let mut x: Vec<f64> = draws8(7, 0, 250_000).into_iter().flatten().collect(); // 2·10⁶
    let n = x.len() as f64;
    // Tail beyond ±R (the ziggurat's separate path): binomial count within 5σ.
    let p_tail = 2.0 * (1.0 - phi.cdf(ZIG_R));
    let tail = x.iter().filter(|v| v.abs() > ZIG_R).count() as f64;
    let sd = (n * p_tail * (1.0 - p_tail)).sqrt();
    assert!((tail - n * p_tail).abs() < 5.0 * sd, "tail count {tail}, expected {}", n * p_tail);
    // Kolmogorov–Smirnov: √n D < 1.95 (p = 0.001).
    x.sort_by(f64::total_cmp);
    let d = x
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            let c = phi.cdf(v);
            (c - k as f64 / n).abs().max(((k + 1) as f64 / n - c).abs())
        })
        .fold(0.0f64, f64::max);
    assert!(d * n.sqrt() < 1.95, "KS √n D = {}", d * n.sqrt());
    // χ² over 1000 equiprobable bins (the wedges are narrow: a wrong wedge test shows here
    // before it shows in D): 999 degrees of freedom, mean 999, sd 44.7; the bound is ≈ 5 sd.
    let bins = 1000usize;
    let mut count = vec![0f64; bins];
    for &v in &x {
        count[((phi.cdf(v) * bins as f64) as usize).min(bins - 1)] += 1.0;
    }
    let e = n / bins as f64;
    let chi2: f64 = count.iter().map(|c| (c - e) * (c - e) / e).sum();
    assert!(chi2 < 999.0 + 5.0 * (2.0f64 * 999.0).sqrt(), "χ² = {chi2}");
}

#[test]
fn moments_are_the_standard_normals_within_their_standard_errors() {
    let x: Vec<f64> = draws8(11, 1000, 500_000).into_iter().flatten().collect(); // 4·10⁶
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let m = |p: i32| x.iter().map(|v| (v - mean).powi(p)).sum::<f64>() / n;
    let (var, skew, kurt) = (m(2), m(3) / m(2).powf(1.5), m(4) / (m(2) * m(2)));
    // Standard errors of the estimates for N(0, 1): 1/√n, √(2/n), √(6/n), √(24/n); 5σ bounds.
    assert!(mean.abs() < 5.0 / n.sqrt(), "mean {mean}");
    assert!((var - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "variance {var}");
    assert!(skew.abs() < 5.0 * (6.0 / n).sqrt(), "skewness {skew}");
    assert!((kurt - 3.0).abs() < 5.0 * (24.0 / n).sqrt(), "kurtosis {kurt}");
}

#[test]
fn lanes_and_lags_are_uncorrelated() {
    let n = 200_000;
    let d = draws8(3, 0, n);
    let corr = |a: &dyn Fn(usize) -> f64, b: &dyn Fn(usize) -> f64, len: usize| {
        (0..len).map(|k| a(k) * b(k)).sum::<f64>() / len as f64
    };
    // |ρ| of two independent N(0,1) samples has sd 1/√n: bound 5/√n.
    let bound = 5.0 / (n as f64).sqrt();
    for a in 0..8 {
        for b in 0..8 {
            for lag in 0..3 {
                if a == b && lag == 0 {
                    continue;
                }
                let len = n - lag;
                let r = corr(&|k| d[k][a], &|k| d[k + lag][b], len);
                assert!(r.abs() < bound, "lanes {a},{b} lag {lag}: ρ = {r}");
            }
        }
    }
    // Adjacent chunks (lane 7 of streams 0..8 and lane 0 of streams 8..16 are streams 7 and 8).
    let e = draws8(3, 8, n);
    let r = corr(&|k| d[k][7], &|k| e[k][0], n);
    assert!(r.abs() < bound, "streams 7, 8: ρ = {r}");
    // And the same stream under two seeds.
    let f = draws8(4, 0, n);
    let r = corr(&|k| d[k][0], &|k| f[k][0], n);
    assert!(r.abs() < bound, "seeds 3, 4: ρ = {r}");
}

#[test]
fn a_streams_deviates_do_not_depend_on_the_lane_count() {
    // 50 000 draws a stream cross the slow paths (wedge, tail) ≈ 600 times each.
    let n = 50_000;
    let eight = draws8(9, 16, n);
    for b in 0..8 {
        let mut one = NormalLanes::<1>::new(9, 16 + b as u64);
        let mut four = NormalLanes::<4>::new(9, 16 + (b as u64 / 4) * 4);
        for (k, row) in eight.iter().enumerate() {
            let x = one.next_normal()[0];
            let y = four.next_normal()[b % 4];
            assert_eq!(row[b].to_bits(), x.to_bits(), "stream {} draw {k}: 8 lanes vs 1", 16 + b);
            assert_eq!(x.to_bits(), y.to_bits(), "stream {} draw {k}: 1 lane vs 4", 16 + b);
        }
    }
}

mod monte_carlo {
    use auvnav::analysis::linear_mc::{run, LinearCase};
    use auvnav::filters::{make_filter, FilterKind};
    use auvnav::math::discretize::Discretisation;
    use auvnav::paper::params::builtin;
    use auvnav::paper::seed::{NoiseScale, SeedModel};

    fn case(runs: usize) -> LinearCase {
        LinearCase {
            model: SeedModel::new(builtin("printed").unwrap()),
            truth: NoiseScale::ONE,
            discretisation: Discretisation::Seed,
            runs,
            seed: 5,
        }
    }

    fn finals(runs: usize, threads: usize) -> (Vec<u64>, Vec<u64>) {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let make = |x0, p0| make_filter::<f64, 13, 2>(FilterKind::Conventional, x0, p0);
        let r = pool.install(|| run::<f64>(&case(runs), &make, &|_| {}).unwrap());
        assert!(r.shared_gain);
        (r.final_errors_m.iter().map(|v| v.to_bits()).collect(), r.rows.iter().map(|r| r.rms_h().to_bits()).collect())
    }

    /// A run's numbers depend only on (seed, run): the runs of a 10-run study (its second chunk
    /// has 2 of 8 lanes in use) are those of a 20-run study bit for bit, and the statistics do
    /// not depend on the thread count.
    #[test]
    fn a_runs_errors_depend_only_on_seed_and_run() {
        let (ten, _) = finals(10, 1);
        let (twenty, rows1) = finals(20, 1);
        let (twenty2, rows2) = finals(20, 2);
        assert_eq!(ten[..], twenty[..10]);
        assert_eq!(twenty, twenty2);
        assert_eq!(rows1, rows2);
    }
}
