//! Noise self-check: the measurement σ that a run's innovations support, beside the σ that was
//! declared.
//!
//! For an update with prior covariance P⁻, measurement matrix H and noise R, the innovation
//! ν = z − H x̂⁻ has covariance S = H P⁻ Hᵀ + R when the model is right (Mehra 1970, the
//! innovation-based estimate of R; Mohamed & Schwarz 1999, J. Geodesy 73, the
//! innovation-based adaptive estimate). Per axis a, over the
//! run's innovations,
//!
//!   R̂_aa = Var(ν_a) − median(S_aa − R_aa),
//!
//! the innovations' own spread less the prior's share the filter predicted for it. Both terms
//! are taken robustly, so that the outliers a gate is there for do not move the answer:
//! Var(ν_a) as (1.4826 · MAD(ν_a))² (the median absolute deviation, scaled to a Gaussian's σ),
//! and the prior's share as a median. Every formed innovation counts, accepted or rejected by the
//! gate: a σ declared too small makes the gate reject the good measurements, and leaving them out
//! would hide exactly what the check is for. The suggested σ is √(mean over axes of R̂_aa); the
//! declared σ is √(mean over axes of median R_aa) (R may vary from ping to ping when measurements
//! carry their own covariance).
//!
//! What it cannot see: a σ declared too small also makes P⁻ too small, so the prior's share is
//! under-counted and the suggestion errs high (on the safe side); a σ declared far too large lets
//! the filter lean on the inertial solution, P⁻ grows, and the suggestion errs low. Errors that
//! the filter models as states (DVL scale factor, offsets) are not in R and do not count. The
//! check flags a mismatch beyond a factor [`FLAG_RATIO`] either way; it does not change the run.
//! Per-beam DVL pings (crate::aiding::beams) are not checked: their records carry no S and R
//! (the update is of whitened pairs). Memory is bounded: at most [`MAX_SAMPLES`] innovations per aid are kept, decimated evenly
//! (every second one, then every fourth, …) when a run has more.

use crate::nav::{Aid, UpdateRecord};
use serde::Serialize;
use std::collections::BTreeMap;

/// A suggested σ further than this factor from the declared one (either way) is flagged.
pub const FLAG_RATIO: f64 = 1.5;

/// Innovations kept per aid before decimation.
pub const MAX_SAMPLES: usize = 1 << 18;

/// Fewer innovations than this give no suggestion (the MAD of a handful says little).
pub const MIN_SAMPLES: usize = 20;

/// One axis of one innovation: ν, S − R, R.
#[derive(Debug, Clone, Copy)]
struct Sample {
    nu: f64,
    prior: f64,
    noise: f64,
}

#[derive(Debug, Default)]
struct AidSamples {
    axes: [Vec<Sample>; 2],
    /// Keep one innovation in `stride`.
    stride: usize,
    seen: usize,
}

/// Collects the innovations of a run, aid by aid ([`NoiseCheck::push`] per update record).
#[derive(Debug, Default)]
pub struct NoiseCheck {
    aids: BTreeMap<&'static str, (Aid, AidSamples)>,
    /// Per aid, Σ NIS and the count over every record with a finite NIS (not decimated).
    nis: BTreeMap<&'static str, (f64, usize)>,
}

/// What the innovations of one aid support.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct NoiseSuggestion {
    /// The aid (`dvl`, `fix`, `range`, …).
    pub aid: &'static str,
    /// Unit of the σ values.
    pub unit: &'static str,
    /// Innovations used (after decimation).
    pub innovations: usize,
    /// The σ the filter was given (√ mean over axes of median R).
    pub declared_sigma: f64,
    /// The σ the innovations support (module docs); 0 when the prior alone explains them.
    pub suggested_sigma: f64,
    /// suggested / declared.
    pub ratio: f64,
    /// The ratio is beyond [`FLAG_RATIO`] either way.
    pub flagged: bool,
    /// Mean NIS over the innovations used, per measurement dimension (≈ 1 when consistent).
    pub nis_per_dof: f64,
}

/// The aid's name in outputs, and the unit (and factor from SI) its σ is shown in.
fn aid_name(aid: Aid) -> (&'static str, &'static str, f64) {
    match aid {
        Aid::Dvl => ("dvl", "m/s", 1.0),
        Aid::Fix => ("fix", "m", 1.0),
        Aid::Range => ("range", "m", 1.0),
        Aid::Depth => ("depth", "m", 1.0),
        Aid::Heading => ("heading", "deg", 180.0 / std::f64::consts::PI),
        Aid::DvlBeams => ("dvl_beams", "m/s", 1.0),
        #[allow(unreachable_patterns)]
        _ => ("other", "", 1.0),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl NoiseCheck {
    /// An empty check.
    pub fn new() -> NoiseCheck {
        NoiseCheck::default()
    }

    /// Count one update record: its innovation is used when one was formed (finite NIS,
    /// finite S and R), whatever the gate decided; its NIS goes into the aid's mean.
    pub fn push(&mut self, r: &UpdateRecord) {
        if !r.nis.is_finite() {
            return;
        }
        let (name, _, _) = aid_name(r.aid);
        let e = self.nis.entry(name).or_insert((0.0, 0));
        e.0 += r.nis;
        e.1 += 1;
        let (_, a) = self.aids.entry(name).or_insert_with(|| (r.aid, AidSamples { stride: 1, ..Default::default() }));
        a.seen += 1;
        if (a.seen - 1) % a.stride != 0 {
            return;
        }
        for i in 0..2 {
            let (nu, s, rv) = (r.innovation[i], r.innovation_variance[i], r.noise_variance[i]);
            if nu.is_finite() && s.is_finite() && rv.is_finite() {
                a.axes[i].push(Sample { nu, prior: s - rv, noise: rv });
            }
        }
        if a.axes[0].len() >= MAX_SAMPLES {
            // Keep every second sample and halve the rate from now on.
            for ax in a.axes.iter_mut() {
                let kept: Vec<Sample> = ax.iter().step_by(2).copied().collect();
                *ax = kept;
            }
            a.stride *= 2;
        }
    }

    /// The suggestion for every aid with at least [`MIN_SAMPLES`] innovations, and the mean NIS
    /// of its records alongside.
    pub fn finish(&self) -> Vec<NoiseSuggestion> {
        let nis = &self.nis;
        let mut out = Vec::new();
        for (name, (aid, a)) in &self.aids {
            let (_, unit, k) = aid_name(*aid);
            let axes: Vec<&Vec<Sample>> = a.axes.iter().filter(|ax| ax.len() >= MIN_SAMPLES).collect();
            if axes.is_empty() {
                continue;
            }
            let (mut est, mut decl) = (0.0, 0.0);
            for ax in &axes {
                let mut nu: Vec<f64> = ax.iter().map(|s| s.nu).collect();
                let m = median(&mut nu);
                let mut dev: Vec<f64> = ax.iter().map(|s| (s.nu - m).abs()).collect();
                let sd = 1.482_602_218_505_602 * median(&mut dev);
                let mut prior: Vec<f64> = ax.iter().map(|s| s.prior).collect();
                let mut noise: Vec<f64> = ax.iter().map(|s| s.noise).collect();
                est += (sd * sd - median(&mut prior)).max(0.0);
                decl += median(&mut noise);
            }
            let n_ax = axes.len() as f64;
            let declared = (decl / n_ax).sqrt() * k;
            let suggested = (est / n_ax).sqrt() * k;
            let ratio = suggested / declared;
            let (nis_sum, nis_n) = nis.get(name).copied().unwrap_or((f64::NAN, 0));
            out.push(NoiseSuggestion {
                aid: name,
                unit,
                innovations: axes[0].len(),
                declared_sigma: declared,
                suggested_sigma: suggested,
                ratio,
                flagged: !(ratio <= FLAG_RATIO && ratio >= 1.0 / FLAG_RATIO),
                nis_per_dof: if nis_n > 0 { nis_sum / nis_n as f64 / n_ax } else { f64::NAN },
            });
        }
        out
    }

    /// [`NoiseCheck::finish`] of the records `records` (each record's NIS counted once per aid,
    /// whatever its status).
    pub fn of<'a>(records: impl IntoIterator<Item = &'a UpdateRecord>) -> Vec<NoiseSuggestion> {
        let mut c = NoiseCheck::new();
        for r in records {
            c.push(r);
        }
        c.finish()
    }
}

impl NoiseSuggestion {
    /// One line for the run's printout: `noise check: dvl σ declared 0.010 m/s, the innovations
    /// suggest 0.045 m/s (4.5×, 690 innovations)`.
    pub fn line(&self) -> String {
        format!(
            "noise check: {} σ declared {:.4} {u}, the innovations suggest {:.4} {u} ({:.2}×, {} innovations, NIS/dof {:.2})",
            self.aid,
            self.declared_sigma,
            self.suggested_sigma,
            self.ratio,
            self.innovations,
            self.nis_per_dof,
            u = self.unit
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::UpdateStatus;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn record(nu: [f64; 2], s: f64, r: f64) -> UpdateRecord {
        let nis = (nu[0] * nu[0] + nu[1] * nu[1]) / s;
        UpdateRecord {
            aid: Aid::Dvl,
            t: 0.0,
            t_state: 0.0,
            lag: 0.0,
            status: UpdateStatus::Updated,
            nis,
            innovation: nu,
            innovation_variance: [s; 2],
            noise_variance: [r; 2],
        }
    }

    /// Innovations drawn with a known true R and prior share: the estimate recovers √R within
    /// the MAD estimator's sampling error (its efficiency is 37 %, so σ̂ has a relative σ of
    /// ≈ 1.17/√(2n) per axis; with n = 4000 and two axes ≈ 1 %; the bound is 5 σ).
    #[test]
    fn recovers_a_known_noise_with_outliers() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (r_true, prior) = (0.045f64.powi(2), 0.01f64.powi(2));
        let declared = 0.01f64.powi(2);
        let g = Normal::new(0.0, (r_true + prior).sqrt()).unwrap();
        let out = Normal::new(0.0, 1.0).unwrap();
        let mut recs = Vec::new();
        for k in 0..4000 {
            // 3 % gross outliers (1 m/s): the gate's business, not the noise's.
            let nu = if k % 33 == 0 { [out.sample(&mut rng), out.sample(&mut rng)] } else { [g.sample(&mut rng), g.sample(&mut rng)] };
            recs.push(record(nu, prior + declared, declared));
        }
        let s = &NoiseCheck::of(&recs)[0];
        assert_eq!(s.aid, "dvl");
        assert!((s.declared_sigma - 0.01).abs() < 1e-12);
        let rel = (s.suggested_sigma - 0.045).abs() / 0.045;
        assert!(rel < 0.05, "suggested {} vs 0.045 (rel {rel})", s.suggested_sigma);
        assert!(s.flagged && (s.ratio - 4.5).abs() < 0.25);
    }

    #[test]
    fn a_matched_noise_is_not_flagged_and_small_runs_give_nothing() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (r, prior) = (0.01f64.powi(2), 0.004f64.powi(2));
        let g = Normal::new(0.0, (r + prior).sqrt()).unwrap();
        let recs: Vec<_> = (0..3000).map(|_| record([g.sample(&mut rng), g.sample(&mut rng)], r + prior, r)).collect();
        let s = &NoiseCheck::of(&recs)[0];
        assert!(!s.flagged, "{s:?}");
        assert!((s.ratio - 1.0).abs() < 0.06, "{s:?}");
        assert!((s.nis_per_dof - 1.0).abs() < 0.06, "{s:?}");
        assert!(NoiseCheck::of(&recs[..MIN_SAMPLES - 1]).is_empty());
    }

    /// Decimation keeps the memory bounded and the answer unchanged in law.
    #[test]
    fn decimates_past_the_cap() {
        let mut c = NoiseCheck::new();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let g = Normal::new(0.0, 0.02).unwrap();
        for _ in 0..(MAX_SAMPLES * 3) {
            c.push(&record([g.sample(&mut rng), g.sample(&mut rng)], 0.0004, 0.0004));
        }
        let a = &c.aids["dvl"].1;
        assert!(a.axes[0].len() <= MAX_SAMPLES && a.axes[0].len() >= MAX_SAMPLES / 2, "{}", a.axes[0].len());
        let s = &c.finish()[0];
        assert!((s.suggested_sigma - 0.02).abs() < 0.001, "{s:?}");
    }
}
