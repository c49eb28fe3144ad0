//! Placeholder until its issue lands.

use crate::error::{Error, Result};

/// Arguments of `shellflip compare`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `shellflip compare`.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::new("'compare' is not built yet"))
}
