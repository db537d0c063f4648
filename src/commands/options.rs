//! Command-line options shared by several subcommands: tuning of the adaptive filters and the
//! consistency monitor.

use crate::analysis::cases::{MonitorOptions, TuningOptions};
use crate::analysis::consistency::{MonitorConfig, Tail};
use crate::filters::{SageHusaTuning, VbTuning};
use clap::Args;

/// Tuning of the adaptive filters (ignored by the others).
#[derive(Debug, Clone, Args)]
pub struct TuningArgs {
    /// Sage–Husa fading factor b (memory ≈ 1/(1 − b) filter steps).
    #[arg(long, default_value_t = SageHusaTuning::default().fading)]
    pub sh_fading: f64,
    /// Sage–Husa floor of each adapted Q_ii, as a multiple of the nominal Q_ii.
    #[arg(long, default_value_t = SageHusaTuning::default().floor)]
    pub sh_floor: f64,
    /// Sage–Husa ceiling of each adapted Q_ii, as a multiple of the nominal Q_ii.
    #[arg(long, default_value_t = SageHusaTuning::default().ceiling)]
    pub sh_ceiling: f64,
    /// Sage–Husa: state indices that may be adapted, comma-separated (default: every state
    /// with a driving noise). Seed model: 2,3 velocity; 7,8,9 gyro x,y,z; 10 DVL offset;
    /// 11 drift angle.
    #[arg(long, value_delimiter = ',')]
    pub sh_states: Option<Vec<usize>>,
    /// VB tuning parameter τ (Huang et al. 2018; paper: 3).
    #[arg(long, default_value_t = VbTuning::default().tau)]
    pub vb_tau: f64,
    /// VB forgetting factor ρ (paper: 1 − e⁻⁴ ≈ 0.98168).
    #[arg(long, default_value_t = VbTuning::default().rho)]
    pub vb_rho: f64,
    /// VB fixed-point iterations N (paper: 10).
    #[arg(long, default_value_t = VbTuning::default().iterations)]
    pub vb_iterations: usize,
}

impl TuningArgs {
    /// The library's options.
    pub fn options(&self) -> TuningOptions {
        TuningOptions {
            sh_fading: self.sh_fading,
            sh_floor: self.sh_floor,
            sh_ceiling: self.sh_ceiling,
            sh_states: self.sh_states.clone(),
            vb_tau: self.vb_tau,
            vb_rho: self.vb_rho,
            vb_iterations: self.vb_iterations,
        }
    }
}

/// The NIS consistency monitor.
#[derive(Debug, Clone, Args)]
pub struct MonitorArgs {
    /// Consistency-monitor window, in filter epochs (the NIS sum over it is tested against χ²).
    #[arg(long, default_value_t = MonitorConfig::default().window)]
    pub monitor_window: usize,
    /// Probability that a consistent filter alarms anywhere in one run.
    #[arg(long, default_value_t = MonitorConfig::default().false_alarm)]
    pub monitor_false_alarm: f64,
    /// Which χ² tails alarm.
    #[arg(long, value_enum, default_value_t = Tail::TwoSided)]
    pub monitor_tail: Tail,
}

impl MonitorArgs {
    /// The library's options.
    pub fn options(&self) -> MonitorOptions {
        MonitorOptions { window: self.monitor_window, false_alarm: self.monitor_false_alarm, tail: self.monitor_tail }
    }
}

/// Where a command writes its outputs, and whether it may replace a previous run's
/// ([`crate::report::out_dir`]): one struct flattened into every command that writes a folder.
#[derive(Debug, Clone, Default, Args)]
pub struct OutArgs {
    /// Output folder (default ./auvnav-out/<command>-<input or case>). One that holds a
    /// previous run's outputs is never overwritten: the outputs go to <folder>-2, -3, …
    /// (named on stderr) unless --force.
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Write into --out even when it holds a previous run's outputs: the files of the names
    /// this command writes are removed first; files of other names are kept.
    #[arg(long)]
    pub force: bool,
}

impl OutArgs {
    /// Refuse, before a long run, an --out that is a file, not a folder.
    pub fn check(&self) -> anyhow::Result<()> {
        Ok(crate::report::check_output_target(self.out.as_deref())?)
    }

    /// The folder the outputs `outputs` go to (created), default `./auvnav-out/<default_name>`:
    /// the stderr note of a numbered folder included.
    pub fn dir<S: AsRef<str>>(&self, default_name: &str, outputs: &[S]) -> anyhow::Result<std::path::PathBuf> {
        fresh_out(self.out.as_deref(), default_name, self.force, outputs)
    }
}

/// The output folder of a run writing `outputs` that must not overwrite a previous one
/// ([`crate::report::fresh_output_dir_for`]), with a note on stderr when it is a numbered one.
pub(crate) fn fresh_out<S: AsRef<str>>(out: Option<&std::path::Path>, default_name: &str, force: bool, outputs: &[S]) -> anyhow::Result<std::path::PathBuf> {
    let (dir, taken) = crate::report::fresh_output_dir_for(out, default_name, force, outputs)?;
    if let Some(t) = taken {
        eprintln!("auvnav: note: {} holds a previous run's outputs: writing to {} (--force replaces them)", t.display(), dir.display());
    }
    Ok(dir)
}

/// The names of a shard's outputs (`--shard I/N`).
pub(crate) const SHARD_OUTPUTS: [&str; 2] = [crate::report::shard::PARTIALS, crate::report::shard::MANIFEST];

/// A progress bar over `runs` Monte Carlo runs.
pub(crate) fn runs_bar(runs: usize, msg: &'static str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(runs as u64);
    bar.set_style(indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} runs").unwrap().progress_chars("=> "));
    bar.set_message(msg);
    bar
}

/// A spinner with the elapsed time on stderr while a job of unknown length runs (shown only
/// when stderr is a terminal, as every indicatif bar); `finish_and_clear` it when done.
pub(crate) fn busy(msg: impl Into<std::borrow::Cow<'static, str>>) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})").unwrap());
    bar.set_message(msg);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// A progress bar over the bytes of the inputs the library reads while it lives
/// ([`crate::formats::progress`]): a bar with the bytes read of the total when every input is
/// a regular file of known size, a spinner with the bytes read otherwise (a FIFO, a device);
/// drawn only when stderr is a terminal, as every indicatif bar. `finish` it when done.
pub(crate) fn bytes_bar(msg: impl Into<std::borrow::Cow<'static, str>>) -> BytesBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg} {bytes} ({elapsed})").unwrap());
    bar.set_message(msg);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let sink = std::sync::Arc::new(BarSink { bar: bar.clone(), unknown: std::sync::atomic::AtomicBool::new(false) });
    BytesBar { bar, _guard: crate::formats::progress::report_to(sink) }
}

/// The bar of [`bytes_bar`] and the registration of its sink.
pub(crate) struct BytesBar {
    bar: indicatif::ProgressBar,
    _guard: crate::formats::progress::SinkGuard,
}

impl BytesBar {
    /// Clear the bar (the sink is removed when `self` is dropped).
    pub(crate) fn finish(self) {
        self.bar.finish_and_clear();
    }
}

struct BarSink {
    bar: indicatif::ProgressBar,
    unknown: std::sync::atomic::AtomicBool,
}

impl crate::formats::progress::Progress for BarSink {
    fn opened(&self, len: Option<u64>) {
        use std::sync::atomic::Ordering;
        match len {
            Some(n) if !self.unknown.load(Ordering::Relaxed) => {
                self.bar.inc_length(n);
                self.bar.set_style(
                    indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} ({elapsed}, {eta} left)").unwrap().progress_chars("=> "),
                );
            }
            Some(_) => {}
            None => {
                // One input of unknown length: the total means nothing, a spinner it is.
                self.unknown.store(true, Ordering::Relaxed);
                self.bar.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg} {bytes} ({elapsed})").unwrap());
            }
        }
    }

    fn read(&self, n: u64) {
        self.bar.inc(n);
    }
}

/// The error a command returns, after writing its outputs, when its run's verdict is
/// "failed": `auvnav` exits with code 3 (not 2: the input was readable, the result is bad).
#[derive(Debug)]
pub struct RunFailed(pub String);

impl std::fmt::Display for RunFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the run failed ({}); its outputs are written but must not be used as a result", self.0)
    }
}

impl std::error::Error for RunFailed {}

/// [`RunFailed`] when the verdict is "failed", quoting the reasons that failed it (never a
/// degraded one that happens to come first).
pub fn verdict_exit(v: &crate::report::verdict::Verdict) -> anyhow::Result<()> {
    if v.failed() {
        let why = if v.failing.is_empty() { v.reasons.first().cloned().unwrap_or_default() } else { v.failing.join("; ") };
        return Err(RunFailed(why).into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::verdict::{judge, RunFacts, Thresholds};

    #[test]
    fn the_exit_message_quotes_the_failing_reasons_not_a_degraded_one() {
        // A lock-out (degraded) comes after the IMU rule in judge's order, a degraded aiding
        // fraction before it: the message must name the IMU failure and the alarm, not them.
        let f = RunFacts {
            aiding_name: "pings".into(),
            aiding_read: 100,
            aiding_used: 40,
            imu: Some((1000, 10)),
            consistency_alarm: true,
            longest_rejection_run: 1000,
            ..RunFacts::default()
        };
        let v = judge(&f, &Thresholds::default());
        assert!(v.failed() && v.reasons[0].starts_with("pings used: 40 of 100"), "{v:?}");
        let msg = verdict_exit(&v).unwrap_err().to_string();
        assert!(msg.contains("IMU rows used: 10 of 1000") && msg.contains("no update was accepted"), "{msg}");
        assert!(!msg.contains("pings used") && !msg.contains("consecutive"), "{msg}");
        // A degraded run does not fail.
        let degraded = judge(&RunFacts { aiding_name: "pings".into(), aiding_read: 100, aiding_used: 40, ..RunFacts::default() }, &Thresholds::default());
        assert!(!degraded.failed() && !degraded.reasons.is_empty() && verdict_exit(&degraded).is_ok(), "{degraded:?}");
    }
}
