//! A trained actor's numbers as `.npz`, for a numpy forward pass, or as one
//! ONNX graph, for ONNX Runtime on a robot (`shellflip export`).
//!
//! Arrays (names and forward pass in `docs/ddpg.md`): `bn.weight`, `bn.bias`,
//! `bn.running_mean`, `bn.running_var`, `bn.eps`, then `l0.weight`,
//! `l0.bias`, … (the last `l{k}` is the output layer, followed by tanh), all
//! `float32`, plus `features` — the input featurization as a string array.

use crate::ddpg::{actor_tensors, feature_names};
use crate::env::{proprio_fields, proprio_units, ActionMode, OBS_FIELDS, OBS_UNITS};
use crate::error::{Error, Result};
use crate::onnx::{Actor, Dense, Features};
use std::path::Path;
use tch::Tensor;

/// A run whose policy is exported, and where to.
struct Run {
    /// The output, checked against the output rule (never one of the run's files).
    target: std::path::PathBuf,
    checkpoint: std::path::PathBuf,
    config: crate::train::Config,
}

impl Run {
    /// The run in `dir`, its checkpoint checked to be the network its
    /// config.json describes, to be exported to `out`.
    fn open(dir: &Path, out: &Path) -> Result<Run> {
        if !dir.is_dir() {
            return Err(Error::new(format!(
                "run directory {} does not exist",
                dir.display()
            )));
        }
        let inputs = crate::rundir::run_files(dir);
        let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
        let target = crate::files::output_target(out, "output", &inputs)?;
        let checkpoint = crate::rundir::checkpoint_path(dir);
        let config = crate::train::read_config(dir)?;
        crate::ddpg::Policy::load_for(&checkpoint, &config.hyper)?;
        Ok(Run {
            target,
            checkpoint,
            config,
        })
    }
}

/// Writes the policy of the run in `dir` to the `.npz` file `npz` (never
/// over one of the run's files); returns the number of arrays written.
pub fn write_npz(dir: &Path, npz: &Path) -> Result<usize> {
    let run = Run::open(dir, npz)?;
    let (target, checkpoint) = (run.target, run.checkpoint);
    let mut tensors = actor_tensors(&checkpoint)?;
    // numpy has no string tensors through tch: the feature names go in as
    // their UTF-8 bytes joined by commas (`bytes(a).decode().split(',')`).
    let names = feature_names(run.config.schedule.action);
    tensors.push((
        "features".into(),
        Tensor::from_slice(names.join(",").as_bytes()),
    ));
    // The npz is built in the temporary directory and then written through
    // the output rule: the zip writer behind `write_npz` prints its own
    // message when its file cannot be completed (a full disk).
    let scratch = std::env::temp_dir().join(format!("shellflip-export-{}.npz", std::process::id()));
    let built = Tensor::write_npz(&tensors, &scratch)
        .map_err(Error::from)
        .and_then(|_| {
            crate::files::read_limited(
                &scratch,
                "the npz",
                crate::files::MAX_CHECKPOINT_BYTES,
                None,
            )
        });
    let _ = std::fs::remove_file(&scratch);
    let bytes = built.map_err(|e| e.context(format!("building {}", scratch.display())))?;
    crate::files::write_bytes(&target, &bytes)?;
    Ok(tensors.len())
}

/// What [`write_onnx`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct OnnxExport {
    /// Size of the file (bytes).
    pub bytes: usize,
    /// The actor's layer widths, input first.
    pub widths: Vec<usize>,
    /// The control rate the policy was trained at (Hz).
    pub control_hz: f64,
}

/// Writes the policy of the run in `dir` to the ONNX file `onnx` (never over
/// one of the run's files): input `observation` (float32, batch × 7, the
/// env's observation in the order of `OBS_FIELDS`; in the joints mode batch ×
/// 41, `OBS_FIELDS` then `proprio_fields`), output `action` (float32, batch ×
/// 1 — 8 in the joints mode —, in [−1, 1]), and in the model's metadata the
/// observation's fields and units, the control rate and the action's meaning.
pub fn write_onnx(dir: &Path, onnx: &Path) -> Result<OnnxExport> {
    let Run {
        target,
        checkpoint,
        config,
    } = Run::open(dir, onnx)?;
    let actor = actor_of(&actor_tensors(&checkpoint)?)?;
    let mode = config.schedule.action;
    let mut fields: Vec<String> = OBS_FIELDS.iter().map(|f| f.to_string()).collect();
    let mut units: Vec<&str> = OBS_UNITS.to_vec();
    if mode == ActionMode::Joints {
        fields.extend(proprio_fields());
        units.extend(proprio_units());
    }
    let names = feature_names(mode);
    let at = |list: &[String], name: &str| list.iter().position(|n| n == name);
    let features = Features {
        obs_dim: fields.len(),
        phi: at(&fields, "phi").unwrap_or(usize::MAX),
        sin_phi: at(&names, "sin_phi").unwrap_or(usize::MAX),
        cos_phi: at(&names, "cos_phi").unwrap_or(usize::MAX),
        copies: names.iter().map(|f| at(&fields, f)).collect(),
        actions: mode.dim(),
    };
    let json = |v: serde_json::Value| v.to_string();
    let action = match mode {
        ActionMode::Swing => {
            "a in [-1, 1]: every hip servo's position target at a * hip_target_max of the model \
             (rad), the knees held straight; hold it for one control period (docs/task.md)"
        }
        ActionMode::Joints => {
            "8 numbers in [-1, 1], hips fl, fr, hl, hr then knees fl, fr, hl, hr: each servo's \
             position target at a * hi for a >= 0, a * -lo below, [lo, hi] its joint's range \
             within its actuator's control range; hold them for one control period (docs/task.md)"
        }
    };
    let metadata = vec![
        (
            "observation_fields".to_string(),
            json(serde_json::json!(fields)),
        ),
        (
            "observation_units".to_string(),
            json(serde_json::json!(units)),
        ),
        ("features".to_string(), names.join(",")),
        ("control_hz".to_string(), config.env.control_hz.to_string()),
        ("action".to_string(), action.to_string()),
        ("action_mode".to_string(), mode.name().to_string()),
        ("task".to_string(), config.env.task().name().to_string()),
        ("mjcf_sha256".to_string(), config.mjcf_sha256.clone()),
        ("seed".to_string(), config.seed.to_string()),
    ];
    let bytes = crate::onnx::actor_model(&actor, &features, &metadata)?;
    crate::files::write_bytes(&target, &bytes)?;
    let mut widths = vec![names.len()];
    widths.extend(actor.layers.iter().map(|l| l.bias.len()));
    Ok(OnnxExport {
        bytes: bytes.len(),
        widths,
        control_hz: config.env.control_hz,
    })
}

/// The actor's batch norm (folded into a scale and shift) and dense layers,
/// from its named tensors (`bn.*`, `l0.weight`, `l0.bias`, …).
fn actor_of(tensors: &[(String, Tensor)]) -> Result<Actor> {
    let get = |name: &str| -> Result<Vec<f32>> {
        let t = tensors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t)
            .ok_or_else(|| Error::new(format!("the actor has no tensor {name}")))?;
        Ok(Vec::<f32>::try_from(t.flatten(0, -1))?)
    };
    let (gamma, beta) = (get("bn.weight")?, get("bn.bias")?);
    let (mean, var) = (get("bn.running_mean")?, get("bn.running_var")?);
    let eps = get("bn.eps")?.first().copied().unwrap_or(0.0);
    let bn_scale: Vec<f32> = gamma
        .iter()
        .zip(&var)
        .map(|(g, v)| g / (v + eps).sqrt())
        .collect();
    let bn_shift = beta
        .iter()
        .zip(&mean)
        .zip(&bn_scale)
        .map(|((b, m), s)| b - m * s)
        .collect();
    let mut layers = Vec::new();
    while tensors
        .iter()
        .any(|(n, _)| *n == format!("l{}.weight", layers.len()))
    {
        let k = layers.len();
        layers.push(Dense {
            weight: get(&format!("l{k}.weight"))?,
            bias: get(&format!("l{k}.bias"))?,
        });
    }
    Ok(Actor {
        bn_scale,
        bn_shift,
        layers,
    })
}
