//! Table 2 as text: one row (`eval`, `train`'s final evaluation) and rows
//! side by side (`compare`), printed on stdout.

use crate::error::Result;
use crate::log::Run;
use crate::metrics::{Stats, Table2, WorstTolerance};
use std::path::PathBuf;

/// Prints `lines` as `label value`, the values in one column `width` wide of labels.
pub fn print_labelled(width: usize, lines: &[(&str, String)]) -> Result<()> {
    for (label, value) in lines {
        crate::outln!("{label:<width$}{value}")?;
    }
    Ok(())
}

/// Prints a Table 2 row as a readable table.
pub fn print_row(row: &Table2) -> Result<()> {
    let stats = |s: &Option<Stats>, unit: &str, missing: &str| match s {
        Some(s) => format!(
            "median {:.2}{unit}  mean {:.2}{unit}  p90 {:.2}{unit}",
            s.median, s.mean, s.p90
        ),
        None => missing.to_string(),
    };
    let stat = |s, unit| stats(s, unit, "n/a (nothing recovered)");
    let effort = |s, unit| stats(s, unit, "not recorded");
    let mut lines = vec![
        ("controller", row.controller.clone()),
        ("task", row.task.clone()),
        (
            "episodes",
            format!("{} ({} unstable)", row.episodes, row.unstable_episodes),
        ),
        ("success rate", format!("{:.1} %", 100.0 * row.success_rate)),
        ("adjustment time", stat(&row.adjustment_time_s, " s")),
        ("swing periods", stat(&row.swing_periods, "")),
        ("actuator energy", effort(&row.actuator_energy_j, " J")),
        ("peak hip torque", effort(&row.peak_hip_torque_nm, " N·m")),
        ("action rate", effort(&row.action_rate_per_s, " /s")),
    ];
    match row.push_success_rate {
        Some(r) => {
            lines.push((
                "push adjustment time",
                stat(&row.push_adjustment_time_s, " s"),
            ));
            lines.push(("success rate, pushed", format!("{:.1} %", 100.0 * r)));
        }
        None => lines.push(("push adjustment time", "not run (no push given)".into())),
    }
    lines.push((
        "push tolerance",
        match row.push_tolerance_n {
            Some(f) => format!("{f:.1} N"),
            None => "not run (no tolerance search)".into(),
        },
    ));
    if let Some(w) = &row.worst_tolerance {
        lines.push((
            "worst-case tolerance",
            format!(
                "{:.1} N, push at {:.2} s along {}y (every {} s, {} N resolution)",
                w.force_n,
                w.time_s,
                if w.direction > 0.0 { "+" } else { "−" },
                w.search.step_s,
                w.search.resolution_n
            ),
        ));
    }
    print_labelled(ROW_LABELS, &lines)?;
    if !row.by_terrain.is_empty() {
        crate::outln!("by terrain kind")?;
    }
    let median = |s: &Option<Stats>, unit: &str| {
        s.map_or_else(|| "n/a".to_string(), |s| format!("{:.2}{unit}", s.median))
    };
    let kinds: Vec<(String, String)> = row
        .by_terrain
        .iter()
        .map(|(kind, r)| {
            (
                format!("  {kind}"),
                format!(
                    "{:.1} % of {} ({} unstable); medians: {}, {} swings, {}, {}",
                    100.0 * r.success_rate,
                    r.episodes,
                    r.unstable_episodes,
                    median(&r.adjustment_time_s, " s"),
                    median(&r.swing_periods, ""),
                    median(&r.actuator_energy_j, " J"),
                    median(&r.action_rate_per_s, " /s"),
                ),
            )
        })
        .collect();
    let kinds: Vec<(&str, String)> = kinds.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    print_labelled(ROW_LABELS, &kinds)
}

/// Width of [`print_row`]'s labels (`eval`'s real-time factor lines up with them).
pub const ROW_LABELS: usize = 24;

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
                .map(|r| crate::compare::paper(&r.controller).map(|p| p[which]))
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
    // The terrain task: success and median time on each kind of ground.
    let kinds: std::collections::BTreeSet<&String> =
        rows.iter().flat_map(|r| r.by_terrain.keys()).collect();
    for kind in kinds {
        line(
            &format!("  {kind}: %, median (s)"),
            rows.iter()
                .map(|r| {
                    r.by_terrain.get(kind).map_or_else(
                        || "-".into(),
                        |k| {
                            format!(
                                "{:.1}, {}",
                                100.0 * k.success_rate,
                                num(median(&k.adjustment_time_s), 2)
                            )
                        },
                    )
                })
                .collect(),
        )?;
    }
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
