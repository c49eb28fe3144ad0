//! `shellflip export`: a trained actor's numbers as `.npz`, for a numpy forward pass.
//!
//! Arrays (names and forward pass in `docs/ddpg.md`): `bn.weight`, `bn.bias`,
//! `bn.running_mean`, `bn.running_var`, `bn.eps`, then `l0.weight`,
//! `l0.bias`, … (the last `l{k}` is the output layer, followed by tanh), all
//! `float32`, plus `features` — the input featurization as a string array.

use crate::control::ddpg::actor_tensors;
use crate::error::{Error, Result};
use std::path::PathBuf;
use tch::Tensor;

/// Names of the actor's input features, in order (the `features` array).
pub const FEATURES: [&str; crate::control::ddpg::FEAT_DIM] = [
    "x",
    "x_dot",
    "theta",
    "theta_dot",
    "sin_phi",
    "cos_phi",
    "phi_dot",
    "contact_force",
];

/// Arguments of `shellflip export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A `train` run directory.
    pub dir: PathBuf,
    /// The .npz file to write.
    #[arg(long)]
    pub npz: PathBuf,
}

/// Runs `shellflip export`.
pub fn run(args: Args) -> Result<()> {
    if !args.dir.is_dir() {
        return Err(Error::new(format!(
            "run directory {} does not exist",
            args.dir.display()
        )));
    }
    let inputs = crate::rundir::run_files(&args.dir);
    let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
    let target = crate::files::output_target(&args.npz, "--npz", &inputs)?;
    let checkpoint = crate::rundir::checkpoint_path(&args.dir);
    // The checkpoint must be the network its config.json describes.
    let config = crate::rundir::read_config(&args.dir)?;
    crate::control::ddpg::Policy::load_for(&checkpoint, &config.hyper)?;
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
    crate::outln!("wrote {} ({} arrays)", args.npz.display(), tensors.len())?;
    Ok(())
}
