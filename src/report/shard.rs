//! Sharded Monte Carlo: `--shard I/N` on `paper`, `simulate` and `compare`, and `auvnav merge`
//! (docs/scaling.md).
//!
//! A study of R runs is cut into the Monte Carlo engine's fixed chunks (8 runs for the linear
//! model, 4 for the closed loop); shard I of N computes the contiguous chunks
//! ⌊(I−1)·C/N⌋ … ⌊I·C/N⌋ − 1 ([`crate::math::words::shard_chunks`]) and writes, instead of the
//! study's outputs, a shard folder:
//!
//! * `partials.bin`: one record per chunk, in chunk order: three little-endian u64 words
//!   (Monte Carlo index within the study, chunk index, word count) then the chunk's partial
//!   sums as exact 64-bit words ([`crate::math::words`]: an f64 is its bit pattern);
//! * `shard.json`, written last (a shard killed half-way has none and is refused): the format,
//!   the command, its arguments (without `--shard` and `--out`), the study's full configuration
//!   (one line per option), the shard's index, the shard count, the run count, and the records'
//!   count and bytes.
//!
//! `auvnav merge DIR... --out DIR` checks that the folders are the N shards of one study
//! (same command, configuration, run count and shard count; each index 1 … N exactly once;
//! `partials.bin` of the recorded size), then runs the study once more with no Monte Carlo run
//! computed: every chunk's partial sums are read back in global chunk order and folded exactly
//! as the single process folds them. Floating-point addition is not associative, but the
//! additions are the same numbers in the same order, so `summary.json` and the CSV files equal
//! those of one process running every run, bit for bit (only wall-time fields such as
//! compare's `us_per_step` differ). What is not a sum — the covariance run of the linear model,
//! run 0's trajectory of the closed loop — is computed again by the merge (deterministic, one
//! run's cost).
//!
//! A shard that holds no chunk (N larger than the chunk count) writes an empty `partials.bin`;
//! the merge accepts it. N may not exceed the run count.

use crate::error::{Error, Result};
use crate::math::words::shard_chunks;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// The manifest's `format` value.
pub const FORMAT: &str = "auvnav-shard";
/// The manifest's `version` value.
pub const VERSION: u64 = 3;
/// The records' file in a shard folder.
pub const PARTIALS: &str = "partials.bin";
/// The manifest's file in a shard folder.
pub const MANIFEST: &str = "shard.json";

/// Which shard a process computes: `index` of `count`, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    /// This shard, 1 … count.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

impl ShardSpec {
    /// Parse `--shard I/N` for a study of `runs` runs: 1 ≤ I ≤ N ≤ runs.
    pub fn parse(text: &str, runs: usize) -> Result<ShardSpec> {
        let bad = |m: String| Error::invalid("shard", format!("--shard \"{text}\": {m}"));
        let (i, n) = text.split_once('/').ok_or_else(|| bad("expected I/N, e.g. 2/8".into()))?;
        let parse = |s: &str, what: &str| s.trim().parse::<usize>().map_err(|e| bad(format!("{what} `{s}` is not a whole number ({e})")));
        let (index, count) = (parse(i, "I")?, parse(n, "N")?);
        if count == 0 || index == 0 || index > count {
            return Err(bad(format!("I must lie in 1 … N, got I = {index}, N = {count}")));
        }
        if count > runs {
            return Err(bad(format!("N = {count} shards exceeds the {runs} runs")));
        }
        Ok(ShardSpec { index, count })
    }
}

/// `shard.json`: what a shard folder holds (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u64,
    /// The subcommand: `paper`, `simulate`, `compare`.
    pub command: String,
    /// Its arguments, without `--shard` and `--out` (what `merge` runs again).
    pub argv: Vec<String>,
    /// The study's full configuration, one option a line (`name: value`).
    pub configuration: Vec<String>,
    /// Input files' text the study depends on (the scenario file), by role.
    pub inputs: Vec<(String, String)>,
    /// This shard, 1-based.
    pub shard: usize,
    /// Shards in all.
    pub shards: usize,
    /// Runs of the whole study.
    pub runs: usize,
    /// Chunk records in `partials.bin`.
    pub records: u64,
    /// Size of `partials.bin`, bytes.
    pub bytes: u64,
}

impl Manifest {
    /// A manifest for shard `spec` of a study; `configuration` is the options' `{:#?}` text.
    pub fn new(command: &str, argv: Vec<String>, configuration: &str, inputs: Vec<(String, String)>, spec: ShardSpec, runs: usize) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            version: VERSION,
            command: command.into(),
            argv,
            configuration: configuration.lines().map(str::to_string).collect(),
            inputs,
            shard: spec.index,
            shards: spec.count,
            runs,
            records: 0,
            bytes: 0,
        }
    }
}

/// The option a configuration line belongs to: its name, dotted under the lines that open
/// the structures around it (`tuning.sh_fading`).
fn option_of(lines: &[String], i: usize) -> String {
    let indent = |s: &str| s.len() - s.trim_start().len();
    let name = |s: &str| s.trim().split(':').next().unwrap_or("").trim().to_string();
    let mut path = vec![name(&lines[i])];
    let mut level = indent(&lines[i]);
    for l in lines[..i].iter().rev() {
        if indent(l) < level && l.trim_end().ends_with('{') {
            level = indent(l);
            if level > 0 {
                path.push(name(l));
            }
        }
    }
    path.reverse();
    path.join(".")
}

/// Writes a shard folder: records as they come, the manifest at the end.
pub struct ShardWriter {
    dir: PathBuf,
    path: PathBuf,
    file: BufWriter<File>,
    manifest: Manifest,
}

impl ShardWriter {
    /// Create `dir` (and remove a stale manifest in it) for the shard `manifest` describes.
    pub fn create(dir: &Path, manifest: Manifest) -> Result<ShardWriter> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("create shard folder", dir, e))?;
        let m = dir.join(MANIFEST);
        if m.exists() {
            std::fs::remove_file(&m).map_err(|e| Error::io("remove stale manifest", &m, e))?;
        }
        let path = dir.join(PARTIALS);
        let file = BufWriter::new(File::create(&path).map_err(|e| Error::io("create", &path, e))?);
        Ok(ShardWriter { dir: dir.to_path_buf(), path, file, manifest })
    }

    /// Append chunk `chunk` of Monte Carlo `mc` of the study.
    pub fn record(&mut self, mc: usize, chunk: usize, words: &[u64]) -> Result<()> {
        let mut bytes = Vec::with_capacity(8 * (3 + words.len()));
        for w in [mc as u64, chunk as u64, words.len() as u64].iter().chain(words) {
            bytes.extend_from_slice(&w.to_le_bytes());
        }
        self.file.write_all(&bytes).map_err(|e| Error::io("write", &self.path, e))?;
        self.manifest.records += 1;
        self.manifest.bytes += bytes.len() as u64;
        Ok(())
    }

    /// Flush the records and write `shard.json`; returns the manifest.
    pub fn finish(mut self) -> Result<Manifest> {
        self.file.flush().map_err(|e| Error::io("write", &self.path, e))?;
        let v = serde_json::to_value(&self.manifest).map_err(|e| Error::write(self.dir.join(MANIFEST), e))?;
        crate::report::write_json(&self.dir.join(MANIFEST), &v)?;
        Ok(self.manifest)
    }
}

/// One shard folder being read back.
struct ShardReader {
    dir: PathBuf,
    path: PathBuf,
    file: BufReader<File>,
    offset: u64,
    size: u64,
    range: std::ops::Range<usize>,
}

impl ShardReader {
    fn err(&self, at: u64, m: impl std::fmt::Display) -> Error {
        Error::Parse { what: self.path.display().to_string(), line: None, message: format!("{}: byte offset {at}: {m}", self.path.display()) }
    }

    fn word(&mut self, what: &str) -> Result<u64> {
        let mut b = [0u8; 8];
        let at = self.offset;
        self.file.read_exact(&mut b).map_err(|e| self.err(at, format!("cannot read {what} ({e})")))?;
        self.offset += 8;
        Ok(u64::from_le_bytes(b))
    }

    /// The next record, which must be chunk `chunk` of Monte Carlo `mc`.
    fn next(&mut self, mc: usize, chunk: usize) -> Result<Vec<u64>> {
        let at = self.offset;
        if at >= self.size {
            return Err(self.err(at, format!("ends before chunk {chunk} of Monte Carlo {mc}; the shard does not belong to this study")));
        }
        let (m, c, len) = (self.word("a record's Monte Carlo index")?, self.word("a record's chunk index")?, self.word("a record's length")?);
        if (m, c) != (mc as u64, chunk as u64) {
            return Err(self.err(at, format!("holds chunk {c} of Monte Carlo {m} where chunk {chunk} of Monte Carlo {mc} belongs")));
        }
        if len > (self.size - self.offset) / 8 {
            return Err(self.err(at, format!("record of {len} words runs past the end of the file ({} bytes)", self.size)));
        }
        let mut bytes = vec![0u8; 8 * len as usize];
        let start = self.offset;
        self.file.read_exact(&mut bytes).map_err(|e| self.err(start, format!("cannot read a record ({e})")))?;
        self.offset += bytes.len() as u64;
        Ok(bytes.chunks_exact(8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes"))).collect())
    }
}

/// The N shards of one study, checked and opened for merging.
pub struct ShardSet {
    /// The first shard's manifest (the others agree with it).
    pub manifest: Manifest,
    shards: Vec<ShardReader>,
}

impl ShardSet {
    /// Read and check the manifests of `dirs` (module docs); refuses, naming the folder and the
    /// field, shards of different studies, a shard given twice, a missing shard, a folder that
    /// is no shard or whose records do not have the recorded size.
    pub fn open(dirs: &[PathBuf]) -> Result<ShardSet> {
        let first = dirs.first().ok_or_else(|| Error::invalid("merge", "merge: no shard folders given"))?;
        let mut read = Vec::with_capacity(dirs.len());
        for d in dirs {
            let p = d.join(MANIFEST);
            let text = std::fs::read_to_string(&p).map_err(|e| {
                Error::io("read shard manifest (a folder written by --shard I/N, complete)", &p, e)
            })?;
            let m: Manifest = serde_json::from_str(&text)
                .map_err(|e| Error::Parse { what: p.display().to_string(), line: Some(e.line() as u64), message: format!("{}: {e}", p.display()) })?;
            if m.format != FORMAT || m.version != VERSION {
                return Err(Error::invalid("format", format!("{}: format `{}` version {}, expected `{FORMAT}` version {VERSION}", d.display(), m.format, m.version)));
            }
            read.push((d.clone(), m));
        }
        let (d0, m0) = (&read[0].0.clone(), read[0].1.clone());
        for (d, m) in &read[1..] {
            let differ = |field: &str, a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug| {
                Error::invalid(
                    "merge",
                    format!("{}: `{field}` is {b:?} but {:?} in {}: the shards are not of one study", d.display(), a, d0.display()),
                )
            };
            if m.command != m0.command {
                return Err(differ("command", &m0.command, &m.command));
            }
            if m.configuration != m0.configuration {
                let i = (0..m.configuration.len().max(m0.configuration.len()))
                    .find(|&i| m.configuration.get(i) != m0.configuration.get(i))
                    .expect("configurations differ somewhere");
                let lines = if i < m.configuration.len() { &m.configuration } else { &m0.configuration };
                let field = option_of(lines, i.min(lines.len() - 1));
                let a = m0.configuration.get(i).map_or("", |s| s.trim());
                let b = m.configuration.get(i).map_or("", |s| s.trim());
                return Err(Error::invalid(
                    "merge",
                    format!("{}: configuration option `{field}` differs from {} (`{b}` vs `{a}`): the shards are not of one study", d.display(), d0.display()),
                ));
            }
            if m.inputs != m0.inputs {
                let role = m.inputs.iter().zip(&m0.inputs).find(|(x, y)| x != y).map_or("inputs".to_string(), |(x, _)| x.0.clone());
                return Err(Error::invalid("merge", format!("{}: the text of input `{role}` differs from {}'s: the shards are not of one study", d.display(), d0.display())));
            }
            if m.runs != m0.runs {
                return Err(differ("runs", &m0.runs, &m.runs));
            }
            if m.shards != m0.shards {
                return Err(differ("shards", &m0.shards, &m.shards));
            }
        }
        let n = m0.shards;
        let mut by_index: Vec<Option<(PathBuf, Manifest)>> = vec![None; n];
        for (d, m) in read {
            if m.shard == 0 || m.shard > n {
                return Err(Error::invalid("shard", format!("{}: `shard` is {} but must lie in 1 … {n}", d.display(), m.shard)));
            }
            if let Some((other, _)) = &by_index[m.shard - 1] {
                return Err(Error::invalid("shard", format!("{}: shard {}/{n} is given twice (also {})", d.display(), m.shard, other.display())));
            }
            let i = m.shard - 1;
            by_index[i] = Some((d, m));
        }
        let missing: Vec<String> = (1..=n).filter(|i| by_index[i - 1].is_none()).map(|i| format!("{i}/{n}")).collect();
        if !missing.is_empty() {
            return Err(Error::invalid(
                "shard",
                format!("merge: shard {} missing ({} of {n} shard folders given, first {})", missing.join(", "), dirs.len(), first.display()),
            ));
        }
        let mut shards = Vec::with_capacity(n);
        for (d, m) in by_index.into_iter().flatten() {
            let path = d.join(PARTIALS);
            let file = File::open(&path).map_err(|e| Error::io("open", &path, e))?;
            let size = file.metadata().map_err(|e| Error::io("read the size of", &path, e))?.len();
            if size != m.bytes {
                return Err(Error::invalid("bytes", format!("{}: {PARTIALS} has {size} bytes, the manifest's `bytes` says {}", d.display(), m.bytes)));
            }
            shards.push(ShardReader { dir: d, path, file: BufReader::new(file), offset: 0, size, range: 0..0 });
        }
        Ok(ShardSet { manifest: m0, shards })
    }

    /// The shards' folders, in index order.
    pub fn dirs(&self) -> Vec<PathBuf> {
        self.shards.iter().map(|s| s.dir.clone()).collect()
    }

    /// The words of chunk `chunk` of Monte Carlo `mc`, of `chunks` chunks in all: the next
    /// record of the shard that owns the chunk. Ask for each Monte Carlo's chunks in order.
    pub fn chunk(&mut self, mc: usize, chunk: usize, chunks: usize) -> Result<Vec<u64>> {
        let n = self.shards.len();
        for (i, s) in self.shards.iter_mut().enumerate() {
            s.range = shard_chunks(i + 1, n, chunks);
        }
        let s = self.shards.iter_mut().find(|s| s.range.contains(&chunk)).ok_or_else(|| {
            Error::invalid("shard", format!("chunk {chunk} of {chunks}: no shard holds it"))
        })?;
        s.next(mc, chunk)
    }

    /// Check that every record was used.
    pub fn finish(self) -> Result<()> {
        for s in &self.shards {
            if s.offset != s.size {
                return Err(s.err(s.offset, format!("{} bytes of records left over: the shard holds more than its study", s.size - s.offset)));
            }
        }
        Ok(())
    }
}

/// Check that the options a merge rebuilt from the shards' arguments have the configuration
/// the shards recorded (`configuration`: their `{:#?}` text).
pub fn check_configuration(set: &ShardSet, configuration: &str) -> Result<()> {
    let lines: Vec<String> = configuration.lines().map(str::to_string).collect();
    if lines != set.manifest.configuration {
        return Err(Error::invalid(
            "argv",
            format!("{}: the recorded arguments {:?} do not give the recorded configuration (a shard of another version of auvnav?)", set.dirs()[0].display(), set.manifest.argv),
        ));
    }
    Ok(())
}

/// The text of a parameter file a study reads (`--params FILE.toml`), as a manifest input: a
/// merge runs the covariance run again from the file, which must not have changed. Built-in
/// sets (`printed`, `nominal`) are part of the configuration and give none.
pub fn params_inputs(params: &str) -> Vec<(String, String)> {
    let p = Path::new(params);
    if params.ends_with(".toml") || p.exists() {
        vec![("params".into(), std::fs::read_to_string(p).unwrap_or_default())]
    } else {
        Vec::new()
    }
}

/// Check that the input files a merge reads again (`inputs`, from [`params_inputs`]) have
/// the text the shards recorded.
pub fn check_inputs(set: &ShardSet, inputs: &[(String, String)]) -> Result<()> {
    for (role, text) in inputs {
        if set.manifest.inputs.iter().find(|(r, _)| r == role).map(|(_, t)| t) != Some(text) {
            return Err(Error::invalid(
                role.as_str(),
                format!("{}: the `{role}` file has changed since the shards were computed: merge with the file they used", set.dirs()[0].display()),
            ));
        }
    }
    Ok(())
}

/// Write one shard of a study: `run` is given the sink of Monte Carlo records (called as
/// `sink(mc, chunk, words)`); the manifest is written when it returns.
pub fn write_shard<R>(dir: &Path, manifest: Manifest, run: impl FnOnce(&mut dyn FnMut(usize, usize, Vec<u64>) -> Result<()>) -> Result<R>) -> Result<(R, Manifest)> {
    let mut w = ShardWriter::create(dir, manifest)?;
    let r = run(&mut |mc, c, words| w.record(mc, c, &words))?;
    Ok((r, w.finish()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_option_is_checked() {
        assert_eq!(ShardSpec::parse("2/3", 10).unwrap(), ShardSpec { index: 2, count: 3 });
        for (t, want) in [("0/3", "1 … N"), ("4/3", "1 … N"), ("1/0", "1 … N"), ("1/11", "exceeds the 10 runs"), ("x/3", "whole number"), ("3", "I/N")] {
            let e = ShardSpec::parse(t, 10).unwrap_err().to_string();
            assert!(e.contains("--shard") && e.contains(want), "{t}: {e}");
        }
    }

    #[test]
    fn a_differing_option_is_named_with_its_structure() {
        let text = format!("{:#?}", crate::report::api::PaperOptions::default());
        let lines: Vec<String> = text.lines().map(str::to_string).collect();
        let i = lines.iter().position(|l| l.trim_start().starts_with("sh_fading")).unwrap();
        assert_eq!(option_of(&lines, i), "tuning.sh_fading");
        let j = lines.iter().position(|l| l.trim_start().starts_with("seed:")).unwrap();
        assert_eq!(option_of(&lines, j), "seed");
    }
}
