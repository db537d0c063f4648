//! The verdict of a run: whether its result can be used, so that a run that navigated nothing
//! (or almost nothing) is never reported as a good one.
//!
//! [`judge`] is a pure function of what the run did — its [`RunFacts`]: aiding records read
//! and used, IMU rows read and used, the longest run of consecutive aiding rejections, updates
//! accepted, a consistency alarm, values that are not finite — and of the [`Thresholds`]. It
//! returns a [`Verdict`]: a [`Level`] and the reasons, each a sentence that says what was
//! seen and which threshold it crossed. The rules, in order (every rule that applies adds its
//! reason; the level is the worst):
//!
//! | condition | level |
//! |---|---|
//! | a non-finite value in the result (position, σ, an error statistic) | failed |
//! | no aiding record read, or none used | failed |
//! | fraction of aiding records used f_a = used / read < `failed_aiding_fraction` (0.05) | failed |
//! | f_a < `degraded_aiding_fraction` (0.5) | degraded |
//! | fraction of IMU rows used f_i < `failed_imu_fraction` (0.5) | failed |
//! | f_i < `degraded_imu_fraction` (0.95) | degraded |
//! | a consistency alarm and no update accepted since the alarm | failed |
//! | a consistency alarm (updates accepted since) | degraded |
//! | longest run of consecutive aiding rejections ≥ `max_rejection_run` (100) | degraded |
//!
//! After the run, [`Verdict::noise`] adds the noise self-check
//! (crate::analysis::noise_check), for the modes that have a filter: an aid whose innovations
//! support a σ more than [`OVERCONFIDENT_RATIO`] (1.5) times the declared one makes the run
//! degraded (the filter's σ is too small by about that factor), more than
//! [`FAILED_NOISE_RATIO`] (10) times failed (the reported σ is meaningless: the aid contradicts
//! the navigation — a DVL mounted backwards, a wrong unit). A declared σ too large (ratio below
//! 1/1.5) is a pessimistic filter: printed by the noise check, not a verdict reason.
//!
//! The `auvnav` command writes the verdict into summary.json (`verdict`, `verdict_reasons`),
//! prints each reason as a `warning:` line on stderr, and exits with code 3 on "failed" (the
//! outputs are still written, so that the user can look at them).

use serde::Serialize;

/// How usable a run's result is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Nothing wrong was seen.
    Ok,
    /// The result exists but part of the input was not used or the filter was in trouble:
    /// look at the reasons before trusting it.
    Degraded,
    /// Nothing or almost nothing was navigated, or the result is not finite: do not use it.
    Failed,
}

impl Level {
    /// The level's name in outputs: `ok`, `degraded`, `failed`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Ok => "ok",
            Level::Degraded => "degraded",
            Level::Failed => "failed",
        }
    }
}

/// The thresholds of [`judge`] (module docs); [`Thresholds::default`] holds the documented
/// values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Fraction of aiding records used below which the run failed.
    pub failed_aiding_fraction: f64,
    /// Fraction of aiding records used below which the run is degraded.
    pub degraded_aiding_fraction: f64,
    /// Fraction of IMU rows used below which the run failed.
    pub failed_imu_fraction: f64,
    /// Fraction of IMU rows used below which the run is degraded.
    pub degraded_imu_fraction: f64,
    /// Consecutive aiding rejections from which the run is degraded (a lock-out).
    pub max_rejection_run: usize,
}

impl Default for Thresholds {
    fn default() -> Thresholds {
        Thresholds {
            failed_aiding_fraction: 0.05,
            degraded_aiding_fraction: 0.5,
            failed_imu_fraction: 0.5,
            degraded_imu_fraction: 0.95,
            max_rejection_run: 100,
        }
    }
}

/// Suggested over declared σ beyond which the run is degraded ([`Verdict::noise`]).
pub const OVERCONFIDENT_RATIO: f64 = crate::analysis::noise_check::FLAG_RATIO;
/// Suggested over declared σ beyond which the run failed ([`Verdict::noise`]).
pub const FAILED_NOISE_RATIO: f64 = 10.0;

/// What a run did, as [`judge`] needs it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFacts {
    /// What the aiding records are called in the reasons (`DVL pings`, `ensembles`, `lines`).
    pub aiding_name: String,
    /// Aiding records read.
    pub aiding_read: usize,
    /// Aiding records used (an accepted update).
    pub aiding_used: usize,
    /// IMU rows read and used, for the modes with an IMU.
    pub imu: Option<(usize, usize)>,
    /// Longest run of consecutive aiding records rejected by the filter (gate, lock-out).
    pub longest_rejection_run: usize,
    /// A consistency monitor raised an alarm.
    pub consistency_alarm: bool,
    /// Updates accepted after the (first) alarm.
    pub updates_after_alarm: usize,
    /// Names of result values that are not finite.
    pub non_finite: Vec<String>,
}

/// A run's verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The worst level any rule gave.
    pub level: Level,
    /// Why, one sentence a reason; empty when `ok`.
    pub reasons: Vec<String>,
    /// The reasons that made the run fail (those of [`reasons`](Self::reasons) at level
    /// "failed", in their order): what the exit message quotes, never a degraded reason.
    #[serde(skip)]
    pub failing: Vec<String>,
}

impl Verdict {
    /// True when the run failed (exit code 3).
    pub fn failed(&self) -> bool {
        self.level == Level::Failed
    }

    /// Add a reason found outside [`judge`]'s rules (a gap in a dead-reckoned track, a live
    /// stream that ended abnormally): the level becomes at least "degraded".
    pub fn degrade(&mut self, reason: String) {
        self.level = self.level.max(Level::Degraded);
        self.reasons.push(reason);
    }

    /// The noise self-check's rule (module docs): degraded or failed for an aid whose
    /// innovations show much more noise than the filter was told.
    pub fn noise(&mut self, suggestions: &[crate::analysis::noise_check::NoiseSuggestion]) {
        for s in suggestions.iter().filter(|s| s.ratio > OVERCONFIDENT_RATIO) {
            let reason = format!(
                "the {} innovations show a σ of {:.4} {u}, {:.1} times the declared {:.4} {u} ({} innovations): the filter's σ is too small",
                s.aid, s.suggested_sigma, s.ratio, s.declared_sigma, s.innovations, u = s.unit
            );
            if s.ratio > FAILED_NOISE_RATIO {
                // First: the reason the exit message quotes is the one that failed the run.
                self.level = Level::Failed;
                let why = format!("{reason} by more than {FAILED_NOISE_RATIO}×: the aid contradicts the navigation (mounting, units, or a broken sensor?)");
                self.failing.push(why.clone());
                self.reasons.insert(0, why);
            } else {
                self.degrade(reason);
            }
        }
    }

    /// Insert `verdict` and `verdict_reasons` into a summary object.
    pub fn insert_into(&self, summary: &mut serde_json::Value) {
        if let Some(m) = summary.as_object_mut() {
            m.insert("verdict".into(), serde_json::json!(self.level.name()));
            m.insert("verdict_reasons".into(), serde_json::json!(self.reasons));
        }
    }
}

fn percent(used: usize, read: usize) -> String {
    format!("{used} of {read} ({:.1} %)", 100.0 * used as f64 / read as f64)
}

/// The verdict of a run (module docs for the rules).
pub fn judge(f: &RunFacts, t: &Thresholds) -> Verdict {
    let mut reasons = Vec::new();
    let mut failing = Vec::new();
    let mut level = Level::Ok;
    let mut add = |l: Level, why: String| {
        level = level.max(l);
        if l == Level::Failed {
            failing.push(why.clone());
        }
        reasons.push(why);
    };
    if !f.non_finite.is_empty() {
        add(Level::Failed, format!("not finite in the result: {}", f.non_finite.join(", ")));
    }
    let name = if f.aiding_name.is_empty() { "aiding records" } else { f.aiding_name.as_str() };
    if f.aiding_read == 0 {
        add(Level::Failed, format!("no {name} read: nothing aided the navigation"));
    } else if f.aiding_used == 0 {
        add(Level::Failed, format!("none of the {} {name} read was used", f.aiding_read));
    } else {
        let fa = f.aiding_used as f64 / f.aiding_read as f64;
        if fa < t.failed_aiding_fraction {
            add(Level::Failed, format!("{name} used: {}, below the failure threshold of {} %", percent(f.aiding_used, f.aiding_read), t.failed_aiding_fraction * 100.0));
        } else if fa < t.degraded_aiding_fraction {
            add(Level::Degraded, format!("{name} used: {}, below {} %", percent(f.aiding_used, f.aiding_read), t.degraded_aiding_fraction * 100.0));
        }
    }
    if let Some((read, used)) = f.imu {
        let fi = if read == 0 { 0.0 } else { used as f64 / read as f64 };
        if fi < t.failed_imu_fraction {
            add(Level::Failed, format!("IMU rows used: {}, below the failure threshold of {} %", percent(used, read.max(1)), t.failed_imu_fraction * 100.0));
        } else if fi < t.degraded_imu_fraction {
            add(Level::Degraded, format!("IMU rows used: {}, below {} %", percent(used, read), t.degraded_imu_fraction * 100.0));
        }
    }
    if f.consistency_alarm {
        if f.updates_after_alarm == 0 {
            add(Level::Failed, "the consistency monitor raised an alarm and no update was accepted after it".into());
        } else {
            add(Level::Degraded, format!("the consistency monitor raised an alarm ({} updates accepted after it)", f.updates_after_alarm));
        }
    }
    if f.longest_rejection_run >= t.max_rejection_run {
        add(Level::Degraded, format!("{} consecutive {name} rejected by the filter (lock-out threshold {})", f.longest_rejection_run, t.max_rejection_run));
    }
    Verdict { level, reasons, failing }
}

/// The longest run of consecutive items for which `rejected` is true.
pub fn longest_run<T>(items: impl IntoIterator<Item = T>, mut rejected: impl FnMut(&T) -> bool) -> usize {
    let (mut best, mut cur) = (0, 0);
    for x in items {
        if rejected(&x) {
            cur += 1;
            best = best.max(cur);
        } else {
            cur = 0;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The noise rule at its thresholds: 1.4× (and a pessimistic 0.2×) leave an ok run ok,
    /// 3× degrades it, 50× fails it with that reason first (the one the exit message quotes).
    #[test]
    fn the_noise_rule_degrades_and_fails_at_its_ratios() {
        use crate::analysis::noise_check::NoiseSuggestion;
        let s = |ratio: f64| NoiseSuggestion {
            aid: "dvl",
            unit: "m/s",
            innovations: 100,
            declared_sigma: 0.01,
            suggested_sigma: 0.01 * ratio,
            ratio,
            flagged: !(1.0 / 1.5..=1.5).contains(&ratio),
            nis_per_dof: ratio * ratio,
        };
        let ok = || judge(&facts(100, 100), &Thresholds::default());
        let mut v = ok();
        v.noise(&[s(1.4), s(0.2)]);
        assert_eq!(v.level, Level::Ok, "{v:?}");
        let mut v = ok();
        v.noise(&[s(3.0)]);
        assert_eq!(v.level, Level::Degraded);
        assert!(v.reasons[0].contains("3.0 times"), "{v:?}");
        let mut v = judge(&facts(100, 40), &Thresholds::default());
        v.noise(&[s(50.0)]);
        assert!(v.failed() && v.reasons.len() == 2 && v.reasons[0].contains("50.0 times"), "{v:?}");
    }

    fn facts(read: usize, used: usize) -> RunFacts {
        RunFacts { aiding_name: "pings".into(), aiding_read: read, aiding_used: used, ..RunFacts::default() }
    }

    #[test]
    fn nothing_used_fails_and_a_good_run_is_ok() {
        let t = Thresholds::default();
        assert_eq!(judge(&facts(100, 100), &t), Verdict { level: Level::Ok, reasons: vec![], failing: vec![] });
        let v = judge(&facts(0, 0), &t);
        assert!(v.failed() && v.reasons[0].contains("no pings read"), "{v:?}");
        let v = judge(&facts(347, 0), &t);
        assert!(v.failed() && v.reasons[0].contains("none of the 347 pings"), "{v:?}");
    }

    #[test]
    fn fractions_cross_their_thresholds_at_the_documented_values() {
        let t = Thresholds::default();
        // 4 of 100 < 5 % → failed; 5 of 100 is not below 5 % → degraded (< 50 %); 50 → ok.
        assert_eq!(judge(&facts(100, 4), &t).level, Level::Failed);
        assert_eq!(judge(&facts(100, 5), &t).level, Level::Degraded);
        assert_eq!(judge(&facts(100, 49), &t).level, Level::Degraded);
        assert_eq!(judge(&facts(100, 50), &t).level, Level::Ok);
        // The seen case: 236 of 4705 IMU rows used (imu.rate 1 Hz for a 10 Hz log).
        let v = judge(&RunFacts { imu: Some((4705, 236)), ..facts(10, 10) }, &t);
        assert!(v.failed() && v.reasons[0].contains("236 of 4705 (5.0 %)"), "{v:?}");
        assert_eq!(judge(&RunFacts { imu: Some((100, 94)), ..facts(10, 10) }, &t).level, Level::Degraded);
        assert_eq!(judge(&RunFacts { imu: Some((100, 95)), ..facts(10, 10) }, &t).level, Level::Ok);
        assert!(judge(&RunFacts { imu: Some((0, 0)), ..facts(10, 10) }, &t).failed());
        // Custom thresholds take effect.
        let strict = Thresholds { degraded_aiding_fraction: 0.99, ..t };
        assert_eq!(judge(&facts(100, 98), &strict).level, Level::Degraded);
    }

    #[test]
    fn alarms_lockouts_and_non_finite_values() {
        let t = Thresholds::default();
        let alarm = RunFacts { consistency_alarm: true, ..facts(100, 90) };
        assert!(judge(&alarm, &t).failed());
        assert_eq!(judge(&RunFacts { updates_after_alarm: 3, ..alarm }, &t).level, Level::Degraded);
        assert_eq!(judge(&RunFacts { longest_rejection_run: 99, ..facts(500, 400) }, &t).level, Level::Ok);
        let v = judge(&RunFacts { longest_rejection_run: 100, ..facts(500, 400) }, &t);
        assert!(v.level == Level::Degraded && v.reasons[0].contains("100 consecutive pings"), "{v:?}");
        let v = judge(&RunFacts { non_finite: vec!["final position".into()], ..facts(10, 10) }, &t);
        assert!(v.failed() && v.reasons[0].contains("final position"));
        // Several rules: every reason is listed, the level is the worst.
        let v = judge(&RunFacts { longest_rejection_run: 200, ..facts(1000, 10) }, &t);
        assert_eq!((v.level, v.reasons.len()), (Level::Failed, 2));
    }

    #[test]
    fn longest_run_counts_consecutive_rejections() {
        let s = ["updated", "rejected", "rejected", "updated", "rejected", "rejected", "rejected", "no-bottom-lock"];
        assert_eq!(longest_run(s, |x| x.starts_with("rejected")), 3);
        assert_eq!(longest_run(Vec::<&str>::new(), |_| true), 0);
    }

    #[test]
    fn the_verdict_goes_into_the_summary() {
        let mut s = serde_json::json!({"mode": "x"});
        judge(&facts(3, 0), &Thresholds::default()).insert_into(&mut s);
        assert_eq!(s["verdict"], "failed");
        assert_eq!(s["verdict_reasons"].as_array().unwrap().len(), 1);
    }
}
