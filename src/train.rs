//! Placeholder until its issue lands.

use crate::error::{Error, Result};

/// Arguments of `shellflip train`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `shellflip train`.
pub fn run(_args: Args) -> Result<()> {
    Err(Error::new("'train' is not built yet"))
}
