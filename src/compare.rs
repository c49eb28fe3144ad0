//! `shellflip compare`: Table 2 side by side for logged runs, from the MCAP files alone.
//!
//! Each file's traces are rebuilt by [`crate::log::read_run`] and go through
//! the same [`crate::metrics::table2`] as `eval`, so a row printed here equals
//! the row `eval --json` printed for that run.

use crate::log::Run;
use crate::metrics::{paper_table2, table2, Table2};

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
pub fn paper(controller: &str) -> Option<[f64; 4]> {
    paper_table2()
        .into_iter()
        .find(|p| p.0 == controller)
        .map(|(_, a, s, p, r)| [a, s, p, r])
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
            ground: None,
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
