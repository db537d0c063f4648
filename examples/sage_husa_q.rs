//! What the Sage–Husa filter estimates in the seed's mis-modelled case (truth: gyro, DVL offset
//! and drift-angle σ ×3, i.e. Q ×9): mean over 20 runs of Q̂_ii / Q_ii(nominal) every 2500 s,
//! and the VB filter's tr R̂ / tr R (the truth's R is the nominal one).
//! Run: `cargo run --release --example sage_husa_q` (quoted in docs/filters.md).

use auvnav::filters::{KalmanFilter, SageHusa, SageHusaTuning, Vb, VbTuning};
use auvnav::paper::params::builtin;
use auvnav::math::discretize::Discretisation;
use auvnav::paper::seed::{NoiseScale, SeedModel};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
fn main() {
    let m = SeedModel::new(builtin("printed").unwrap());
    let one = NoiseScale::ONE;
    let truth = NoiseScale::mismatched(3.0);
    let p0 = SMatrix::<f64, 13, 13>::from_diagonal(&m.p0_diag(&one));
    let p0t = m.p0_diag(&truth).map(f64::sqrt);
    let qt = m.qk_diag(&truth).map(f64::sqrt);
    let qn = m.qk_diag(&one);
    let mut acc = vec![[0.0f64; 13]; 6];
    let mut r_ratio = [0.0f64; 6];
    for run in 0..20 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(run);
        let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
        let mut x = SVector::<f64, 13>::from_fn(|i, _| p0t[i] * n());
        let mut f = SageHusa::new(SVector::zeros(), p0, SageHusaTuning::default());
        let mut vb = Vb::<f64, 13, 2>::new(SVector::zeros(), p0, VbTuning::default());
        for k in 1..=m.epochs {
            let (phi, q) = m.discretise(k, &one, Discretisation::Seed);
            x = phi * x;
            for i in 0..13 { if qt[i] != 0.0 { x[i] += qt[i] * n(); } }
            let h = m.measurement_matrix(k as f64 * m.step);
            let z = h * x + SVector::<f64, 2>::from_fn(|_, _| 0.005 * n());
            KalmanFilter::<f64, 13, 2>::predict(&mut f, &phi, &q);
            f.update(&z, &h, &m.r(&one)).unwrap();
            vb.predict(&phi, &q);
            vb.update(&z, &h, &m.r(&one)).unwrap();
            if k % 250 == 0 {
                let d = f.q_estimate().unwrap();
                for i in 0..13 { if qn[i] > 0.0 { acc[k / 250 - 1][i] += d[i] / qn[i] / 20.0; } }
                r_ratio[k / 250 - 1] += vb.r_estimate().trace() / m.r(&one).trace() / 20.0;
            }
        }
    }
    for (j, a) in acc.iter().enumerate() {
        println!("t={} ratio Q̂/Q_nom: vE {:.2} vN {:.2} gx {:.2} gy {:.2} gz {:.2} off {:.2} drift {:.2}", (j + 1) * 2500, a[2], a[3], a[7], a[8], a[9], a[10], a[11]);
        println!("          VB: tr R̂ / tr R = {:.2}", r_ratio[j]);
    }
}
