//! A trained actor's numbers as `.npz`, for a numpy forward pass (`shellflip export`).
//!
//! Arrays (names and forward pass in `docs/ddpg.md`): `bn.weight`, `bn.bias`,
//! `bn.running_mean`, `bn.running_var`, `bn.eps`, then `l0.weight`,
//! `l0.bias`, … (the last `l{k}` is the output layer, followed by tanh), all
//! `float32`, plus `features` — the input featurization as a string array.

use crate::ddpg::{actor_tensors, FEATURES};
use crate::error::{Error, Result};
use std::path::Path;
use tch::Tensor;

/// Writes the policy of the run in `dir` to the `.npz` file `npz` (never
/// over one of the run's files); returns the number of arrays written.
pub fn write_npz(dir: &Path, npz: &Path) -> Result<usize> {
    if !dir.is_dir() {
        return Err(Error::new(format!(
            "run directory {} does not exist",
            dir.display()
        )));
    }
    let inputs = crate::rundir::run_files(dir);
    let inputs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    let target = crate::files::output_target(npz, "output", &inputs)?;
    let checkpoint = crate::rundir::checkpoint_path(dir);
    // The checkpoint must be the network its config.json describes.
    let config = crate::train::read_config(dir)?;
    crate::ddpg::Policy::load_for(&checkpoint, &config.hyper)?;
    let mut tensors = actor_tensors(&checkpoint)?;
    // numpy has no string tensors through tch: the feature names go in as
    // their UTF-8 bytes joined by commas (`bytes(a).decode().split(',')`).
    tensors.push((
        "features".into(),
        Tensor::from_slice(FEATURES.join(",").as_bytes()),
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
