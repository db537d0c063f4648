//! Output folders: where a command writes, and the rule that a previous run's outputs are never
//! overwritten unless asked.
//!
//! Every command that writes files into `--out DIR` (default `./auvnav-out/<name>`) chooses
//! its folder with [`fresh_output_dir_for`], given the names of the files it writes:
//!
//! - DIR does not exist, or holds none of those names (an empty folder made for the run, or
//!   a folder of other files, e.g. the input's own): DIR is used as it is (created if missing);
//! - DIR holds one of those names (a previous run's outputs) and `force`: those files are
//!   removed, then DIR is used — files of other names (the inputs, notes) are kept;
//! - DIR holds one of those names, no `force`: the first of `DIR-2`, `DIR-3`, … that holds
//!   none, and the caller says on stderr where the outputs went (the previous outputs stay
//!   byte for byte as they were);
//! - a file, not a folder, at DIR: [`Error::Invalid`] for key `out`, naming it.
//!
//! Deciding by the command's own file names, not by "the folder is non-empty", keeps
//! `--out` pointing at a folder of other files usable (the outputs join them) while a second
//! run still never mixes its files with the first's. The names are a superset of what one run
//! writes (say, `track_smoothed.csv` also when this run does not smooth), so `--force` leaves no
//! stale output of an earlier run with other options beside the new ones.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The output folder: `out` if given, else `./auvnav-out/<default_name>`; created if missing.
/// It does not look at what the folder holds: commands use [`fresh_output_dir_for`].
pub fn output_dir(out: Option<&Path>, default_name: &str) -> Result<PathBuf> {
    let dir = folder(out, default_name);
    check_output_target(Some(&dir))?;
    std::fs::create_dir_all(&dir).map_err(|e| Error::io("create output folder", &dir, e))?;
    Ok(dir)
}

/// The files a processing run (`process logs|pd0|waterlinked|bag`) writes in its output
/// folder (`--force` removes those of a previous run before writing).
pub const RUN_OUTPUTS: [&str; 7] = ["summary.json", "track.csv", "track.geojson", "track.svg", "gps_error.csv", "track_smoothed.csv", "report.html"];

/// True when `dir` holds a previous processing run's outputs (one of [`RUN_OUTPUTS`]).
pub fn holds_outputs(dir: &Path) -> bool {
    holds_any(dir, &RUN_OUTPUTS)
}

fn holds_any<S: AsRef<str>>(dir: &Path, outputs: &[S]) -> bool {
    outputs.iter().any(|f| dir.join(f.as_ref()).exists())
}

fn folder(out: Option<&Path>, default_name: &str) -> PathBuf {
    match out {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("auvnav-out").join(default_name),
    }
}

/// Refuse an output folder that cannot be one: something other than a folder exists at
/// `out`. Commands call it before a long run, so the refusal comes before the hours of work.
pub fn check_output_target(out: Option<&Path>) -> Result<()> {
    if let Some(p) = out {
        if p.exists() && !p.is_dir() {
            return Err(Error::invalid("out", format!("--out {}: it is a file, not a folder; give a folder (new or existing) for the outputs", p.display())));
        }
    }
    Ok(())
}

/// [`fresh_output_dir_for`] with the processing runs' outputs, [`RUN_OUTPUTS`].
pub fn fresh_output_dir(out: Option<&Path>, default_name: &str, force: bool) -> Result<(PathBuf, Option<PathBuf>)> {
    fresh_output_dir_for(out, default_name, force, &RUN_OUTPUTS)
}

/// The output folder of a run writing the files `outputs` that must not overwrite a previous
/// run's (module docs): `out` (or `./auvnav-out/<default_name>`) when it holds none of
/// `outputs`; else, with `force`, the same folder with those files removed; else the first of
/// `<folder>-2`, `<folder>-3`, … that holds none. Returns the folder (created) and, when it is
/// a numbered one, the folder it stands for.
pub fn fresh_output_dir_for<S: AsRef<str>>(out: Option<&Path>, default_name: &str, force: bool, outputs: &[S]) -> Result<(PathBuf, Option<PathBuf>)> {
    let dir = folder(out, default_name);
    check_output_target(Some(&dir))?;
    if !holds_any(&dir, outputs) {
        return Ok((output_dir(Some(&dir), default_name)?, None));
    }
    if force {
        for f in outputs {
            let p = dir.join(f.as_ref());
            if p.is_file() {
                std::fs::remove_file(&p).map_err(|e| Error::io("remove previous output", &p, e))?;
            }
        }
        return Ok((dir, None));
    }
    // `--out .` has no file name: number the folder's real name.
    let named = if dir.file_name().is_some() { dir.clone() } else { std::fs::canonicalize(&dir).map_err(|e| Error::io("resolve output folder", &dir, e))? };
    let name = named.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| default_name.to_string());
    for k in 2..10_000 {
        let cand = named.with_file_name(format!("{name}-{k}"));
        if (!cand.exists() || cand.is_dir()) && !holds_any(&cand, outputs) {
            return Ok((output_dir(Some(&cand), default_name)?, Some(dir)));
        }
    }
    Err(Error::invalid("out", format!("--out {}: it and {name}-2 … {name}-9999 all hold previous outputs; give another folder or --force", dir.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_previous_runs_outputs_are_never_overwritten_without_force() {
        let base = tempfile::tempdir().unwrap();
        let d = base.path().join("run");
        // A folder with no outputs (the input's folder) is used as it is.
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("input.jsonl"), "x").unwrap();
        assert_eq!(fresh_output_dir(Some(&d), "x", false).unwrap(), (d.clone(), None));
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        let (d2, was) = fresh_output_dir(Some(&d), "x", false).unwrap();
        assert_eq!((d2.clone(), was), (base.path().join("run-2"), Some(d.clone())));
        std::fs::write(d2.join("track.csv"), "").unwrap();
        assert_eq!(fresh_output_dir(Some(&d), "x", false).unwrap().0, base.path().join("run-3"));
        // --force: the same folder, the previous outputs removed, other files kept.
        assert_eq!(fresh_output_dir(Some(&d), "x", true).unwrap(), (d.clone(), None));
        assert!(!d.join("summary.json").exists() && d.join("input.jsonl").exists());
    }

    #[test]
    fn the_commands_own_names_decide_and_a_file_is_refused() {
        let base = tempfile::tempdir().unwrap();
        let d = base.path().join("shard");
        std::fs::create_dir_all(&d).unwrap();
        // summary.json is not a shard's output: the folder is free for a shard.
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        let names = ["shard.json", "partials.bin"];
        assert_eq!(fresh_output_dir_for(Some(&d), "x", false, &names).unwrap(), (d.clone(), None));
        std::fs::write(d.join("partials.bin"), "").unwrap();
        // A file where the next number would go is skipped, not written into.
        std::fs::write(base.path().join("shard-2"), "not a folder").unwrap();
        assert_eq!(fresh_output_dir_for(Some(&d), "x", false, &names).unwrap().0, base.path().join("shard-3"));
        let f = base.path().join("shard-2");
        let e = fresh_output_dir_for(Some(&f), "x", false, &names).unwrap_err();
        assert!(matches!(&e, Error::Invalid { key, .. } if key == "out") && e.to_string().contains(&f.display().to_string()), "{e}");
        assert!(output_dir(Some(&f), "x").is_err());
    }
}
