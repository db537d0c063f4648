//! The folder tree is the architecture: each top folder of `src/` is a layer, and a layer may
//! use only the layers before it in [`LAYERS`] (data flows one way, from the mathematics up to
//! the command line). `formats` and `sim` are siblings: neither may use the other.
//!
//! The check reads every `.rs` under `src/` and finds its `crate::<top>` references (paths and
//! `use crate::{a::…, b::…}` groups) in code, not in comments. Test code may use any layer: a
//! file is read up to its first `#[cfg(test)]` line (by convention its `mod tests` at the end),
//! and a file named `tests.rs` (a test module of its own) is skipped. `lib.rs` and `main.rs`,
//! which only declare and run the layers, are exempt, and so is `error.rs`: the crate-wide
//! error type, which wraps the layers' own errors and which every layer may use
//! (`crate::error`).

use std::path::{Path, PathBuf};

/// The layers in dependency order, with their rank; equal ranks are siblings.
const LAYERS: [(&str, u32); 13] = [
    ("math", 0),
    ("earth", 1),
    ("ins", 2),
    ("filters", 3),
    ("aiding", 4),
    ("nav", 5),
    ("formats", 6),
    ("sim", 6),
    ("paper", 7),
    ("analysis", 8),
    ("report", 9),
    ("commands", 10),
    ("cli", 11),
];

/// The crate-wide module every layer may use: the error type (`src/error.rs`).
const CRATE_WIDE: &str = "error";

fn rank(layer: &str) -> Option<u32> {
    LAYERS.iter().find(|(n, _)| *n == layer).map(|&(_, r)| r)
}

/// The layer of a file: its top folder under `src/`, or its stem for a file directly in it.
fn layer_of(rel: &Path) -> String {
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    first.strip_suffix(".rs").unwrap_or(&first).to_string()
}

/// The code of a file, comments removed, up to its test code; one entry per line.
fn code_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        let code = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        out.push((i + 1, code.to_string()));
    }
    out
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The top modules named inside a `crate::{ … }` group starting at `s` (just after the `{`),
/// which may run over several lines: the first identifier of each item at depth 1.
fn group_tops(s: &str) -> Vec<String> {
    let (mut depth, mut tops, mut start) = (1usize, Vec::new(), true);
    let mut chars = s.char_indices().peekable();
    while let Some((k, c)) = chars.next() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    break;
                }
            }
            ',' if depth == 1 => start = true,
            c if start && depth == 1 && (c.is_alphabetic() || c == '_') => {
                tops.push(ident_at(&s[k..]).to_string());
                start = false;
            }
            _ => {}
        }
    }
    tops
}

/// Every `crate::<top>` reference of a file's code: (line, top, the line's text).
fn references(text: &str) -> Vec<(usize, String, String)> {
    let lines = code_lines(text);
    let mut out = Vec::new();
    for (idx, (no, line)) in lines.iter().enumerate() {
        let mut rest = line.as_str();
        while let Some(k) = rest.find("crate::") {
            // Not part of a longer path such as `auvnav_crate::` or `$crate::`.
            let before = rest[..k].chars().last();
            let after = &rest[k + "crate::".len()..];
            rest = after;
            if matches!(before, Some(c) if c.is_alphanumeric() || c == '_' || c == '$') {
                continue;
            }
            if let Some(group) = after.strip_prefix('{') {
                // The group may continue on the following lines.
                let mut text = group.to_string();
                for (_, l) in lines.iter().skip(idx + 1).take(50) {
                    text.push('\n');
                    text.push_str(l);
                }
                for top in group_tops(&text) {
                    out.push((*no, top, line.trim().to_string()));
                }
            } else {
                let top = ident_at(after);
                if !top.is_empty() {
                    out.push((*no, top.to_string(), line.trim().to_string()));
                }
            }
        }
    }
    out
}

/// The violations of one file: "file:line: layer `a` uses `b` (…)".
fn violations(rel: &Path, text: &str) -> Vec<String> {
    let layer = layer_of(rel);
    let Some(own) = rank(&layer) else {
        return vec![format!("{}: layer `{layer}` is not in LAYERS (tests/architecture.rs); place it in the order", rel.display())];
    };
    let mut out = Vec::new();
    for (no, top, line) in references(text) {
        if top == layer || top == "self" || top == "super" || top == CRATE_WIDE {
            continue;
        }
        let why = match rank(&top) {
            None => Some(format!("`crate::{top}` is not a layer")),
            Some(r) if r > own => Some(format!("`{layer}` must not use the later layer `{top}`")),
            Some(r) if r == own => Some(format!("`{layer}` and `{top}` are siblings and must not use each other")),
            _ => None,
        };
        if let Some(why) = why {
            out.push(format!("src/{}:{no}: {why}: {line}", rel.display()));
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn layers_only_use_earlier_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut all = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let exempt = rel == Path::new("lib.rs")
            || rel == Path::new("main.rs")
            || rel == Path::new("error.rs")
            || rel.file_name().unwrap() == "tests.rs";
        if exempt {
            continue;
        }
        checked += 1;
        all.extend(violations(rel, &std::fs::read_to_string(f).unwrap()));
    }
    assert!(checked > 40, "only {checked} files under src/ were checked");
    assert!(all.is_empty(), "{} dependencies against the layer order:\n{}", all.len(), all.join("\n"));
}

/// The check itself finds planted violations, and lets through what is allowed.
#[test]
fn the_check_catches_planted_violations() {
    let planted = "//! Docs may mention crate::cli freely.\n\
                   use crate::math::units::Qty;\n\
                   use crate::{earth::EarthModel,\n    sim::trajectory::Truth};\n\
                   fn f() { let _ = crate::formats::logs::read_imu; }\n\
                   #[cfg(test)]\nmod tests { use crate::cli; }\n";
    let v = violations(Path::new("aiding/dvl.rs"), planted);
    assert_eq!(v.len(), 2, "{v:#?}");
    assert!(v[0].starts_with("src/aiding/dvl.rs:3: `aiding` must not use the later layer `sim`"), "{}", v[0]);
    assert!(v[1].starts_with("src/aiding/dvl.rs:5: `aiding` must not use the later layer `formats`"), "{}", v[1]);
    // Siblings.
    let v = violations(Path::new("sim/closed_loop.rs"), "use crate::formats::pd0::Pd0;\n");
    assert!(v.len() == 1 && v[0].contains("siblings"), "{v:?}");
    // A file directly under src/ is its own layer; a later one may use every earlier one.
    assert!(violations(Path::new("cli.rs"), "use crate::commands;\nuse crate::math::real::Real;\n").is_empty());
    // Every layer may use the crate-wide error type, the first one included.
    assert!(violations(Path::new("math/units.rs"), "use crate::error::{Error, Result};\n").is_empty());
    assert!(violations(Path::new("math/units.rs"), "use crate::{error::Error, earth::Wgs84};\n").len() == 1);
    // An unknown folder must be placed in the order.
    assert_eq!(violations(Path::new("extra/mod.rs"), "").len(), 1);
}
