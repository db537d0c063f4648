//! `auvnav identify`: which of the seed model's noise levels can one run's DVL record reveal?
//! See [`crate::analysis::identify`] for the definitions of the shares and of the Cramér–Rao
//! bound; this module builds the seed's sources and writes the results.

use crate::analysis::identify::{analyse, Identifiability, Model, Source};
use crate::commands::paper::NoiseCase;
use crate::math::discretize::van_loan;
use crate::ins::error_model::{idx, StateMatrix, StateVector, M, N};
use crate::report::{num, output_dir, write_csv, write_json};
use crate::math::discretize::Discretisation;
use crate::paper::seed::{NoiseScale, SeedModel};
use anyhow::{bail, Result};
use clap::Args;
use nalgebra::SMatrix;
use serde_json::{json, Map, Value};
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub(crate) struct IdentifyArgs {
    /// Parameter set: `printed`, `nominal`, or a TOML file with one set.
    #[arg(long, default_value = "printed")]
    pub params: String,
    /// Evaluation point: the filter's own noise (matched) or the seed's mis-modelled truth
    /// (gains stay the nominal filter's; the Fisher information is taken at the truth).
    #[arg(long, value_enum, default_value_t = NoiseCase::Matched)]
    pub noise: NoiseCase,
    /// In the mis-modelled case, true σ of gyro drifts, DVL offset and drift angle divided by
    /// the filter's.
    #[arg(long, default_value_t = 3.0)]
    pub mismatch_factor: f64,
    /// Discretisation of Φ and Q_k.
    #[arg(long, value_enum, default_value_t = Discretisation::Seed)]
    pub discretisation: Discretisation,
    /// Output folder (default: ./auvnav-out/identify-<params>-<noise>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The parameter sources of the seed's model, in output order, with the state indices whose
/// P₀ / Q entries they own (R for `dvl_noise`).
pub const SOURCES: [(&str, &[usize]); 8] = [
    ("gyro_x", &[idx::EPS_X]),
    ("gyro_y", &[idx::EPS_Y]),
    ("gyro_z", &[idx::EPS_Z]),
    ("accel", &[idx::VE, idx::VN]),
    ("dvl_offset", &[idx::DVL_OFFSET]),
    ("drift_angle", &[idx::DRIFT_ANGLE]),
    ("scale_factor", &[idx::SCALE]),
    ("dvl_noise", &[]),
];
/// The initial position, velocity and attitude spread: no scale parameter, but part of Σ.
const INITIAL: [usize; 7] = [idx::LAT, idx::LON, idx::VE, idx::VN, idx::PHI_E, idx::PHI_N, idx::PHI_U];

fn mask(v: &StateVector, keep: &[usize]) -> StateMatrix {
    let mut d = StateVector::zeros();
    for &i in keep {
        d[i] = v[i];
    }
    StateMatrix::from_diagonal(&d)
}

/// The seed model's sources at noise scale `k`.
pub fn seed_sources(m: &SeedModel, k: &NoiseScale, how: Discretisation) -> Vec<Source<N, M>> {
    let p0 = m.p0_diag(k);
    let qd = m.qk_diag(k);
    let qc = m.qc_diag(k);
    let q_of = |keep: &[usize]| -> Vec<StateMatrix> {
        match how {
            Discretisation::Seed => vec![mask(&qd, keep)],
            Discretisation::VanLoan => (1..=m.epochs)
                .map(|e| van_loan(&m.system_matrix((e - 1) as f64 * m.step), &mask(&qc, keep), m.step).1)
                .collect(),
        }
    };
    let mut out: Vec<Source<N, M>> = SOURCES
        .iter()
        .map(|(name, keep)| Source {
            name: (*name).to_string(),
            // accel owns the velocity *driving* noise only; the initial velocity spread is the
            // initial state's.
            p0: if *name == "accel" { StateMatrix::zeros() } else { mask(&p0, keep) },
            q: q_of(keep),
            r: if *name == "dvl_noise" { m.r(k) } else { SMatrix::zeros() },
            parameter: true,
        })
        .collect();
    out.push(Source {
        name: "initial_state".into(),
        p0: mask(&p0, &INITIAL),
        q: vec![StateMatrix::zeros()],
        r: SMatrix::zeros(),
        parameter: false,
    });
    out
}

/// Run the analysis for a seed model at truth scale `truth` with the nominal filter's gains.
pub fn identify_seed(m: &SeedModel, truth: &NoiseScale, how: Discretisation) -> Identifiability {
    let one = NoiseScale::ONE;
    let phi: Vec<StateMatrix> = (1..=m.epochs).map(|k| m.discretise(k, &one, how).0).collect();
    let h = (1..=m.epochs).map(|k| m.measurement_matrix(k as f64 * m.step)).collect();
    let model = Model { phi, h, sources: seed_sources(m, truth, how) };
    let nominal = seed_sources(m, &one, how);
    let lat = m.lat_at_epoch(m.epochs);
    let (a, b) = (m.earth.radius, m.earth.radius * lat.cos());
    analyse(&model, &nominal, &|p| p[(idx::LAT, idx::LAT)] * a * a + p[(idx::LON, idx::LON)] * b * b)
}

pub(crate) fn run(a: &IdentifyArgs) -> Result<()> {
    if !(a.mismatch_factor.is_finite() && a.mismatch_factor > 0.0) {
        bail!("--mismatch-factor must be a positive number, got {}", a.mismatch_factor);
    }
    let params = crate::paper::params::resolve(&a.params)?;
    let model = SeedModel::new(params);
    let (truth, noise_name) = match a.noise {
        NoiseCase::Matched => (NoiseScale::ONE, "matched"),
        NoiseCase::Mismatched => (NoiseScale::mismatched(a.mismatch_factor), "mismatched"),
    };
    let params_name = if a.params.ends_with(".toml") {
        std::path::Path::new(&a.params).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
    } else {
        a.params.clone()
    };
    let dir = output_dir(a.out.as_deref(), &format!("identify-{params_name}-{noise_name}"))?;
    let start = std::time::Instant::now();
    let res = identify_seed(&model, &truth, a.discretisation);
    let elapsed = start.elapsed().as_secs_f64();

    let entry = |s: &crate::analysis::identify::SourceResult| {
        json!({
            "innovation_share": num(s.innovation_share),
            "position_share": num(s.position_share),
            "crlb_log_scale_sd": if s.parameter { num(s.crlb_log_scale_sd_alone) } else { Value::Null },
            "crlb_log_scale_sd_joint": if s.parameter { num(s.crlb_log_scale_sd) } else { Value::Null },
        })
    };
    let mut sources = Map::new();
    let mut other = Map::new();
    for s in &res.sources {
        if s.parameter {
            sources.insert(s.name.clone(), entry(s));
        } else {
            other.insert(s.name.clone(), entry(s));
        }
    }
    let names: Vec<&str> = SOURCES.iter().map(|s| s.0).collect();
    let mat = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<Value>> {
        (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| num(m[(i, j)])).collect()).collect()
    };
    let summary = json!({
        "params": params_name,
        "noise": noise_name,
        "mismatch_factor": if a.noise == NoiseCase::Mismatched { a.mismatch_factor } else { 1.0 },
        "discretisation": a.discretisation,
        "epochs": model.epochs,
        "step_s": model.step,
        "sources": Value::Object(sources),
        "other_sources": Value::Object(other),
        "fisher_names": names,
        "fisher_log_scale": mat(&res.fisher),
        "crlb_correlation": res.crlb_correlation.as_ref().map(|c| json!(mat(c))),
        "definitions": {
            "innovation_share": "sum over epochs of tr C_k^j / sum over all sources (incl. initial_state), C_k^j = innovation covariance due to source j alone with the nominal filter's gains",
            "position_share": "horizontal position error variance (m^2) at the last epoch due to source j alone, nominal gains, / sum over all sources",
            "crlb_log_scale_sd": "1/sqrt(I_jj), I_jj = 1/2 tr(S^-1 dS/dl S^-1 dS/dl) the Fisher information of the complete DVL record about l = ln(sigma scale) of this source, every other scale known",
            "crlb_log_scale_sd_joint": "sqrt((I^-1)_jj): all eight scales estimated jointly from the same record (null if I is singular)",
        },
    });
    write_json(&dir.join("summary.json"), &summary)?;
    write_csv(
        &dir.join("identify.csv"),
        &["source", "innovation_share", "position_share", "crlb_log_scale_sd", "crlb_log_scale_sd_joint"],
        res.sources.iter().map(|s| {
            vec![
                s.name.clone(),
                format!("{:.6e}", s.innovation_share),
                format!("{:.6e}", s.position_share),
                if s.parameter { format!("{:.6e}", s.crlb_log_scale_sd_alone) } else { String::new() },
                if s.parameter { format!("{:.6e}", s.crlb_log_scale_sd) } else { String::new() },
            ]
        }),
    )?;
    println!("Noise identifiability, {params_name} params, {noise_name} truth, {} epochs of {} s", model.epochs, model.step);
    println!("{:<14} {:>12} {:>12} {:>16} {:>16}", "source", "innov. share", "pos. share", "CRLB sd ln s", "(joint)");
    for s in &res.sources {
        println!(
            "{:<14} {:>12.3e} {:>12.3e} {:>16} {:>16}",
            s.name,
            s.innovation_share,
            s.position_share,
            if s.parameter { format!("{:.3e}", s.crlb_log_scale_sd_alone) } else { "–".into() },
            if s.parameter { format!("{:.3e}", s.crlb_log_scale_sd) } else { "–".into() },
        );
    }
    println!("wrote {} ({elapsed:.2} s)", dir.display());
    Ok(())
}
