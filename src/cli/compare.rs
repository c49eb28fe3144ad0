//! `shellflip compare`: Table 2 side by side for logged runs ([`crate::compare`]).

use crate::compare;
use crate::error::Result;
use std::path::PathBuf;

/// Arguments of `shellflip compare`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MCAP files written by `eval --log` (or `train`), one column each.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print one JSON object `{"runs": [row, …]}`, each row as `eval --json` prints it.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shellflip compare`.
pub fn run(args: Args) -> Result<()> {
    let runs = args
        .files
        .iter()
        .map(|f| crate::log::read_run(f))
        .collect::<Result<Vec<_>>>()?;
    let rows = compare::rows(&runs);
    let cut: Vec<&PathBuf> = args
        .files
        .iter()
        .zip(&runs)
        .filter(|(_, r)| !r.complete)
        .map(|(f, _)| f)
        .collect();
    for f in &cut {
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "warning: {} is cut short (a killed run?): only its complete episodes are used",
            f.display()
        );
    }
    if args.json {
        // Each row serialized exactly as `eval --json` prints it (field order
        // included); files cut short are named under "cut_short".
        let rows = rows
            .iter()
            .map(serde_json::to_string)
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let cut_short = if cut.is_empty() {
            String::new()
        } else {
            let names: Vec<String> = cut.iter().map(|f| f.display().to_string()).collect();
            format!(",\"cut_short\":{}", serde_json::to_string(&names)?)
        };
        crate::outln!("{{\"runs\":[{}]{cut_short}}}", rows.join(","))?;
    } else {
        super::render::print_table(&args.files, &runs, &rows)?;
    }
    Ok(())
}
