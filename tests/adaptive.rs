//! Adaptive filters and the consistency monitor on the seed's model and on Huang et al.'s
//! (2018) example. Oracles: the Kalman filter given the true noise (Huang), the Joseph filter
//! on the same random numbers (seed), and the χ² distribution of the NIS (monitor).

use auvnav::analysis::consistency::{Monitor, MonitorConfig};
use auvnav::analysis::huang2018::{self, Entry, NoiseModel};
use auvnav::analysis::linear_mc::{self, LinearCase, LinearResult};
use auvnav::filters::{make_filter, FilterKind, KalmanFilter};
use auvnav::paper::params::builtin;
use auvnav::math::real::Real;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{SMatrix, SVector};

fn seed_case(truth: NoiseScale, runs: usize) -> LinearCase {
    LinearCase {
        model: SeedModel::new(builtin("printed").unwrap()),
        truth,
        discretisation: Discretisation::Seed,
        runs,
        seed: 1,
    }
}

fn run_seed<T: Real>(case: &LinearCase, kind: FilterKind) -> LinearResult {
    let make = |x0, p0| make_filter::<T, 13, 2>(kind, x0, p0);
    linear_mc::run::<T>(case, &make, &|_| {}).unwrap()
}

type Maker<T> = Box<dyn Fn(SVector<T, 4>, SMatrix<T, 4, 4>) -> Box<dyn KalmanFilter<T, 4, 2>> + Sync>;

fn huang<T: Real>(runs: usize) -> Vec<(String, f64, f64, usize)> {
    let vb: Maker<T> = Box::new(|x0, p0| make_filter::<T, 4, 2>(FilterKind::Vb, x0, p0));
    let sh: Maker<T> = Box::new(|x0, p0| make_filter::<T, 4, 2>(FilterKind::SageHusa, x0, p0));
    let jos = huang2018::joseph::<T>;
    let entries = vec![
        Entry { label: "kf-nominal".into(), noise: NoiseModel::Nominal, make: &jos },
        Entry { label: "kf-true".into(), noise: NoiseModel::TrueConstant, make: &jos },
        Entry { label: "vb".into(), noise: NoiseModel::Nominal, make: vb.as_ref() },
        Entry { label: "sage-husa".into(), noise: NoiseModel::Nominal, make: sh.as_ref() },
    ];
    huang2018::run::<T>(&entries, runs, 3, &Monitor::new(MonitorConfig::default(), 2, huang2018::STEPS))
        .into_iter()
        .map(|r| (r.label.clone(), r.armse_pos(), r.nees_pos_mean(), r.failed_updates))
        .collect()
}

/// The paper's claim (Fig. 1): VB's position ARMSE is far below the nominal filter's and close
/// to the true-noise filter's. 40 runs × 1000 steps: the ARMSE varies by about 1 % between
/// seeds (`auvnav compare --case huang2018 --runs 40 --seed S`, S = 1…4: VB 4.10–4.13 m,
/// kf-true 3.72–3.76 m, kf-nominal 9.63–9.71 m), so the margins (VB < 0.6 × nominal,
/// VB < 1.2 × true) are not met by chance.
#[test]
fn vb_on_huang2018_is_far_below_nominal_and_close_to_true() {
    let r = huang::<f64>(40);
    let get = |n: &str| r.iter().find(|x| x.0 == n).unwrap();
    let (nom, tru, vb) = (get("kf-nominal").1, get("kf-true").1, get("vb").1);
    assert!(vb < 0.6 * nom, "vb {vb} nominal {nom}");
    assert!(vb < 1.2 * tru && vb > tru * 0.95, "vb {vb} true {tru}");
    // The true-noise filter is consistent: position NEES ≈ 2 (2 dof).
    assert!((get("kf-true").2 - 2.0).abs() < 0.15, "{}", get("kf-true").2);
    assert!(r.iter().all(|x| x.3 == 0));
}

#[test]
fn f32_runs_every_adaptive_filter_on_huang2018() {
    let r64 = huang::<f64>(10);
    let r32 = huang::<f32>(10);
    for (a, b) in r64.iter().zip(&r32) {
        assert_eq!(b.3, 0, "{} failed updates in f32", b.0);
        // Same random numbers: f32 rounding moves the ARMSE by far less than 1 %.
        assert!((a.1 / b.1 - 1.0).abs() < 1e-2, "{}: {} vs {}", a.0, a.1, b.1);
    }
}

/// Adaptation must not hurt when the model is right: on the same random numbers, the adaptive
/// filters' RMS horizontal error stays within 5 % of the Joseph filter's at every checkpoint.
#[test]
fn adaptive_filters_cost_at_most_5_percent_in_the_matched_seed_case() {
    let case = seed_case(NoiseScale::ONE, 40);
    let jos = run_seed::<f64>(&case, FilterKind::Joseph);
    for kind in [FilterKind::SageHusa, FilterKind::Vb] {
        let res = run_seed::<f64>(&case, kind);
        for t in [3000.0, 6000.0, 9000.0, 12000.0, 15000.0] {
            let at = |r: &LinearResult| r.rows.iter().find(|x| (x.t - t).abs() < 1.0).unwrap().rms_h();
            let ratio = at(&res) / at(&jos);
            assert!(ratio < 1.05, "{:?} at {t} s: {ratio}", kind);
        }
        assert_eq!(res.failed_updates, 0);
    }
}

#[test]
fn f32_runs_the_adaptive_filters_on_the_seed_model() {
    let case = seed_case(NoiseScale::ONE, 8);
    for kind in [FilterKind::SageHusa, FilterKind::Vb] {
        let a = run_seed::<f64>(&case, kind);
        let b = run_seed::<f32>(&case, kind);
        assert_eq!(b.failed_updates, 0);
        let (x, y) = (a.rows.last().unwrap().rms_h(), b.rows.last().unwrap().rms_h());
        assert!(y.is_finite() && (x / y - 1.0).abs() < 0.05, "{kind:?}: {x} vs {y}");
    }
}

/// The monitor stays silent when the noise model is right and fires when the truth's system
/// noise is three times larger (the seed's Fig. 3), for the default window and 1 % false alarm.
#[test]
fn monitor_fires_in_the_mismodelled_case_only() {
    let monitor_of = |r: &LinearResult| {
        let times: Vec<f64> = r.rows.iter().map(|x| x.t).collect();
        Monitor::new(MonitorConfig::default(), 2, r.rows.len()).summarise(&r.nis_runs, &times)
    };
    let matched = run_seed::<f64>(&seed_case(NoiseScale::ONE, 50), FilterKind::Joseph);
    let m = monitor_of(&matched);
    // 1 % per run: P(more than 4 of 50 alarm) < 2e-4.
    assert!(!m.consistency_alarm && m.alarmed_runs <= 4, "{m:?}");
    let mis = run_seed::<f64>(&seed_case(NoiseScale::mismatched(3.0), 50), FilterKind::Joseph);
    let s = monitor_of(&mis);
    assert!(s.consistency_alarm && s.alarmed_runs >= 45, "{s:?}");
    assert!(s.first_alarm_s.unwrap() <= 3000.0);
}

/// Same seed → bit-identical results whatever the thread count, on the per-run path of the
/// data-dependent filters.
#[test]
fn adaptive_monte_carlo_is_thread_count_independent() {
    let case = seed_case(NoiseScale::mismatched(3.0), 20);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let a = one.install(|| run_seed::<f64>(&case, FilterKind::Vb));
    let b = two.install(|| run_seed::<f64>(&case, FilterKind::Vb));
    assert_eq!(a.nis_runs, b.nis_runs);
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!(x.rms_n.to_bits(), y.rms_n.to_bits());
        assert_eq!(x.sigma_e.to_bits(), y.sigma_e.to_bits());
    }
}
