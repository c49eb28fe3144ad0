//! `shellflip export`: a trained actor as `.npz` (its numbers, for numpy) or
//! as one ONNX graph (for ONNX Runtime on a robot) ([`crate::export`]).

use crate::error::Result;
use std::path::PathBuf;

/// Arguments of `shellflip export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A `train` run directory.
    pub dir: PathBuf,
    /// The .npz file to write: the actor's arrays (`docs/ddpg.md`).
    #[arg(long, required_unless_present = "onnx")]
    pub npz: Option<PathBuf>,
    /// The .onnx file to write: the actor as one graph, raw observation in,
    /// action in [-1, 1] out (`docs/deploy.md`).
    #[arg(long)]
    pub onnx: Option<PathBuf>,
}

/// Runs `shellflip export`.
pub fn run(args: Args) -> Result<()> {
    if let Some(npz) = &args.npz {
        let arrays = crate::export::write_npz(&args.dir, npz)?;
        crate::outln!("wrote {} ({arrays} arrays)", npz.display())?;
    }
    if let Some(onnx) = &args.onnx {
        let e = crate::export::write_onnx(&args.dir, onnx)?;
        let widths: Vec<String> = e.widths.iter().map(usize::to_string).collect();
        crate::outln!(
            "wrote {} ({} bytes; actor {}, observation in, action out, at {} Hz)",
            onnx.display(),
            e.bytes,
            widths.join(" → "),
            e.control_hz
        )?;
    }
    Ok(())
}
