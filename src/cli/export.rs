//! `shellflip export`: a trained actor's numbers as `.npz` ([`crate::export`]).

use crate::error::Result;
use std::path::PathBuf;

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
    let arrays = crate::export::write_npz(&args.dir, &args.npz)?;
    crate::outln!("wrote {} ({arrays} arrays)", args.npz.display())?;
    Ok(())
}
