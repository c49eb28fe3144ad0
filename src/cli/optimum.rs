//! `shellflip optimum`: the offline time-optimal bang-bang sequence ([`crate::optimum`]).

use crate::error::Result;
use crate::optimum::{convergence, scripted, search, Cem, Optimum};
use crate::robot::Robot;
use crate::sim::Model;

/// Arguments of `shellflip optimum`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The robot's MJCF file.
    pub mjcf: std::path::PathBuf,
    /// Sequences per iteration.
    #[arg(long, default_value_t = 20)]
    pub population: usize,
    /// Iterations.
    #[arg(long, default_value_t = 10)]
    pub iterations: usize,
    /// Initial standard deviation of the durations (s).
    #[arg(long, default_value_t = 0.2)]
    pub sigma: f64,
    /// Seed of the sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also run with twice the population and with twice the iterations and
    /// report how much the best time changes (the convergence check).
    #[arg(long)]
    pub check: bool,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shellflip optimum`.
pub fn run(args: Args) -> Result<()> {
    let cem = Cem {
        population: args.population,
        iterations: args.iterations,
        sigma_s: args.sigma,
        seed: args.seed,
        threads: args.threads.unwrap_or_else(crate::eval::default_threads),
    };
    // Checked before any work; the field `sigma_s` is the flag `--sigma`.
    cem.validate().map_err(|e| {
        e.rename_settings(|s| match s {
            "sigma_s" => "--sigma".to_string(),
            other => super::flags::flag(other),
        })
    })?;
    let model = Model::from_xml_file(&args.mjcf)?;
    let robot = Robot::new(&model)?;
    let (start, scripted_s) = scripted(&model, &robot)?;
    let cap = 2.0 * scripted_s;
    let base = search(&model, &robot, &start, &cem, cap)?;
    let checks = if args.check {
        Some(convergence(&model, &robot, &start, &cem, cap)?)
    } else {
        None
    };
    let change = |o: &Optimum| (o.time_s - base.time_s).abs() / base.time_s;
    if args.json {
        let mut v = serde_json::json!({
            "scripted_s": scripted_s,
            "search": cem,
            "optimum": base,
        });
        if let Some((wide, long)) = &checks {
            v["double_population"] =
                serde_json::json!({"optimum": wide, "relative_change": change(wide)});
            v["double_iterations"] =
                serde_json::json!({"optimum": long, "relative_change": change(long)});
        }
        return crate::outln!("{v}");
    }
    crate::outln!("scripted bangbang, nominal start   {scripted_s:.2} s")?;
    let show = |label: &str, o: &Optimum| {
        crate::outln!(
            "{label:<35}{:.2} s  segments {:?} s, ramp {:.2} s",
            o.time_s,
            o.plan
                .segments_s
                .iter()
                .map(|d| (d * 100.0).round() / 100.0)
                .collect::<Vec<_>>(),
            o.plan.ramp_s
        )
    };
    show(
        &format!("optimum ({} × {})", cem.population, cem.iterations),
        &base,
    )?;
    if let Some((wide, long)) = &checks {
        show(
            &format!("2 × population ({})", wide_label(&cem, true)),
            wide,
        )?;
        crate::outln!("{:<35}{:.2} %", "  change", 100.0 * change(wide))?;
        show(
            &format!("2 × iterations ({})", wide_label(&cem, false)),
            long,
        )?;
        crate::outln!("{:<35}{:.2} %", "  change", 100.0 * change(long))?;
    }
    Ok(())
}

/// The label of a convergence check's search: twice the population or twice the iterations.
fn wide_label(cem: &Cem, population: bool) -> String {
    if population {
        format!("{} × {}", 2 * cem.population, cem.iterations)
    } else {
        format!("{} × {}", cem.population, 2 * cem.iterations)
    }
}
