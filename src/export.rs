//! Placeholder until its issue lands.

use crate::error::{Error, Result};

/// Arguments of `shellflip export`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `shellflip export`.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::new("'export' is not built yet"))
}
