//! `shellflip compare`: Table 2 side by side for logged runs, from the MCAP files alone.
//!
//! Each file's traces are rebuilt by [`crate::log::read_run`] and go through
//! the same [`crate::metrics::table2`] as `eval`, so a row printed here equals
//! the row `eval --json` printed for that run.

use crate::error::Result;
use crate::log::Run;
use crate::metrics::{paper_table2, table2, Stats, Table2, WorstTolerance};
use std::path::PathBuf;

/// Table 2 rows of the runs, in order; `push_tolerance_rel` relative to the
/// first DDPG run's tolerance when there is one (1 for that run itself).
pub fn rows(runs: &[Run]) -> Vec<Table2> {
    let mut rows: Vec<Table2> = runs
        .iter()
        .map(|r| Table2 {
            task: r.task(),
            worst_tolerance: r.worst_tolerance.clone(),
            ..table2(&r.controller, &r.traces, r.push_tolerance_n.flatten())
        })
        .collect();
    let first_ddpg = rows.iter().position(|r| r.controller == "ddpg");
    if let Some(i) = first_ddpg {
        let ddpg = rows[i].push_tolerance_n;
        for (j, row) in rows.iter_mut().enumerate() {
            row.push_tolerance_rel = match (row.push_tolerance_n, ddpg) {
                // The reference itself, as `eval --controller ddpg` reports it.
                (Some(_), _) if j == i => Some(1.0),
                (Some(f), Some(d)) if d > 0.0 => Some(f / d),
                _ => None,
            };
        }
    }
    rows
}

/// The paper's figures for `controller`: (adjustment time, swing periods, push adjustment, tolerance rel).
fn paper(controller: &str) -> Option<[f64; 4]> {
    paper_table2()
        .into_iter()
        .find(|p| p.0 == controller)
        .map(|(_, a, s, p, r)| [a, s, p, r])
}

/// Prints the rows as a table: one column per run, with the paper's figure and
/// the difference under each metric the paper reports.
pub fn print_table(files: &[PathBuf], runs: &[Run], rows: &[Table2]) -> Result<()> {
    let name = |p: &PathBuf| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let width = files
        .iter()
        .map(|f| name(f).len())
        .chain(rows.iter().map(|r| r.controller.len()))
        .max()
        .unwrap_or(0)
        .max(12)
        + 2;
    let line = |label: &str, cells: Vec<String>| {
        let mut s = format!("{label:<28}");
        for c in cells {
            s.push_str(&format!("{c:>width$}"));
        }
        crate::outln!("{}", s.trim_end())
    };
    let num = |v: Option<f64>, prec: usize| {
        v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.prec$}"))
    };
    let median = |s: &Option<Stats>| s.map(|s| s.median);
    let with_paper =
        |label: &str, values: Vec<Option<f64>>, which: usize, prec: usize| -> Result<()> {
            line(label, values.iter().map(|v| num(*v, prec)).collect())?;
            let refs: Vec<Option<f64>> = rows
                .iter()
                .map(|r| paper(&r.controller).map(|p| p[which]))
                .collect();
            line(
                "  paper",
                refs.iter()
                    .map(|p| p.map_or_else(|| "-".into(), |p| format!("{p:.prec$}")))
                    .collect(),
            )?;
            line(
                "  difference",
                values
                    .iter()
                    .zip(&refs)
                    .map(|(v, p)| match (v, p) {
                        (Some(v), Some(p)) => format!("{:+.prec$}", v - p),
                        _ => "-".into(),
                    })
                    .collect(),
            )
        };
    line("", rows.iter().map(|r| r.controller.clone()).collect())?;
    line("file", files.iter().map(name).collect())?;
    line("task", rows.iter().map(|r| r.task.clone()).collect())?;
    line(
        "episodes (unstable)",
        rows.iter()
            .map(|r| format!("{} ({})", r.episodes, r.unstable_episodes))
            .collect(),
    )?;
    line(
        "complete file",
        runs.iter()
            .map(|r| if r.complete { "yes" } else { "cut short" }.to_string())
            .collect(),
    )?;
    line(
        "success rate (%)",
        rows.iter()
            .map(|r| format!("{:.1}", 100.0 * r.success_rate))
            .collect(),
    )?;
    with_paper(
        "adjustment time, median (s)",
        rows.iter().map(|r| median(&r.adjustment_time_s)).collect(),
        0,
        2,
    )?;
    line(
        "  mean / p90 (s)",
        rows.iter()
            .map(|r| {
                r.adjustment_time_s
                    .map_or_else(|| "n/a".into(), |s| format!("{:.2} / {:.2}", s.mean, s.p90))
            })
            .collect(),
    )?;
    with_paper(
        "swing periods, median",
        rows.iter().map(|r| median(&r.swing_periods)).collect(),
        1,
        1,
    )?;
    with_paper(
        "push adjustment, median (s)",
        rows.iter()
            .map(|r| median(&r.push_adjustment_time_s))
            .collect(),
        2,
        2,
    )?;
    line(
        "success rate, pushed (%)",
        rows.iter()
            .map(|r| num(r.push_success_rate.map(|v| 100.0 * v), 1))
            .collect(),
    )?;
    line(
        "push tolerance (N)",
        rows.iter().map(|r| num(r.push_tolerance_n, 1)).collect(),
    )?;
    with_paper(
        "push tolerance (rel. DDPG)",
        rows.iter().map(|r| r.push_tolerance_rel).collect(),
        3,
        2,
    )?;
    line(
        "actuator energy, median (J)",
        rows.iter()
            .map(|r| num(median(&r.actuator_energy_j), 1))
            .collect(),
    )?;
    line(
        "peak hip torque, median (N·m)",
        rows.iter()
            .map(|r| num(median(&r.peak_hip_torque_nm), 2))
            .collect(),
    )?;
    line(
        "action rate, median (1/s)",
        rows.iter()
            .map(|r| num(median(&r.action_rate_per_s), 2))
            .collect(),
    )?;
    let worst = |cell: &dyn Fn(&WorstTolerance) -> String| {
        rows.iter()
            .map(|r| {
                r.worst_tolerance
                    .as_ref()
                    .map_or_else(|| "not measured".to_string(), cell)
            })
            .collect::<Vec<_>>()
    };
    line(
        "worst-case tolerance (N)",
        worst(&|w| format!("{:.1}", w.force_n)),
    )?;
    line(
        "  push at (s), direction",
        worst(&|w| {
            let sign = if w.direction > 0.0 { "+" } else { "−" };
            format!("{:.2} {sign}y", w.time_s)
        }),
    )?;
    line(
        "  every (s) / resolution (N)",
        worst(&|w| format!("{} / {}", w.search.step_s, w.search.resolution_n)),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::{Event, Trace};
    use std::collections::BTreeMap;

    fn run(controller: &str, tolerance: Option<f64>) -> Run {
        let trace = Trace {
            episode: 0,
            seed: 1,
            edge_angle: 1.0,
            push: None,
            samples: Vec::new(),
            events: vec![Event::Truncated { t: 20.0 }],
            poses: Vec::new(),
        };
        Run {
            metadata: BTreeMap::new(),
            controller: controller.into(),
            traces: vec![trace],
            push_tolerance_n: Some(tolerance),
            worst_tolerance: None,
            complete: true,
        }
    }

    #[test]
    fn tolerance_is_relative_to_the_ddpg_run() {
        let r = rows(&[
            run("pid", Some(5.0)),
            run("ddpg", Some(20.0)),
            run("lqr", None),
        ]);
        let rel: Vec<Option<f64>> = r.iter().map(|r| r.push_tolerance_rel).collect();
        assert_eq!(rel, [Some(0.25), Some(1.0), None]);
        // Without a DDPG run there is nothing to be relative to.
        assert_eq!(rows(&[run("pid", Some(5.0))])[0].push_tolerance_rel, None);
        // A DDPG run that tolerates nothing is still 1 of itself, as `eval` says.
        let r = rows(&[run("pid", Some(5.0)), run("ddpg", Some(0.0))]);
        assert_eq!(
            (r[0].push_tolerance_rel, r[1].push_tolerance_rel),
            (None, Some(1.0))
        );
    }
}
