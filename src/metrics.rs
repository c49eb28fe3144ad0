//! Table 2 of the paper, computed from traces alone.
//!
//! The same functions serve live `eval` runs and traces read back from MCAP
//! (`compare`), so both always agree. Definitions: `docs/task.md`.

use crate::rollout::Trace;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Hysteresis (rad) for reading the sign of φ̇ off the roll φ itself: the
/// rolling direction changes once φ has come back this far from its latest
/// extremum. The gyro's φ̇ also carries the legs' reaction (it chatters at
/// ≈ 3 Hz while they swing), which would count as rocking otherwise.
pub const ROLL_HYSTERESIS: f64 = 0.05;

/// Sim time from the start until the recovered hold window began (s), if recovered.
pub fn adjustment_time_s(trace: &Trace) -> Option<f64> {
    let start = trace.samples.first().map_or(0.0, |s| s.t);
    trace.recovered_since().map(|since| since - start)
}

/// Full rocking periods before the flip: half the number of sign changes of
/// φ̇ (the direction of φ, with [`ROLL_HYSTERESIS`]) before |φ| first
/// exceeds the edge angle. `None` when |φ| never exceeds it (no flip).
pub fn swing_periods(trace: &Trace) -> Option<f64> {
    let mut changes = 0usize;
    let mut direction = 0i8;
    let first = trace.samples.first()?;
    let mut extremum = first.obs.phi;
    for s in &trace.samples {
        let phi = s.obs.phi;
        if phi.abs() > trace.edge_angle {
            return Some(changes as f64 / 2.0);
        }
        match direction {
            1 if phi > extremum => extremum = phi,
            -1 if phi < extremum => extremum = phi,
            _ => {
                let now = if phi > extremum + ROLL_HYSTERESIS {
                    1
                } else if phi < extremum - ROLL_HYSTERESIS {
                    -1
                } else {
                    0
                };
                if now != 0 && now != direction {
                    if direction != 0 {
                        changes += 1;
                    }
                    direction = now;
                    extremum = phi;
                }
            }
        }
    }
    None
}

/// Actuator energy of the episode, ∫ Σ|τ·q̇| dt over every actuator (J);
/// `None` for a trace without it (a log written before it was recorded).
pub fn actuator_energy_j(trace: &Trace) -> Option<f64> {
    let e: f64 = trace.samples.iter().map(|s| s.actuator_energy_j).sum();
    (e.is_finite() && !trace.samples.is_empty()).then_some(e)
}

/// Largest |hip torque| of the episode (N·m); `None` as for [`actuator_energy_j`].
pub fn peak_hip_torque_nm(trace: &Trace) -> Option<f64> {
    let mut peak: Option<f64> = None;
    for s in &trace.samples {
        if !s.peak_hip_torque_nm.is_finite() {
            return None;
        }
        peak = Some(peak.map_or(s.peak_hip_torque_nm, |p| p.max(s.peak_hip_torque_nm)));
    }
    peak
}

/// Action rate: Σ|a_k − a_{k−1}| over the episode divided by its duration
/// (per second; an action jumping from −1 to 1 and back once a second is 4/s).
/// In the joints mode |a_k − a_{k−1}| is the largest change of any of the
/// eight motors, which is the 1-D mode's when the hips move together and the
/// knees hold. `None` for an episode of fewer than two steps.
pub fn action_rate_per_s(trace: &Trace) -> Option<f64> {
    let first = trace.samples.first()?;
    let end = trace
        .events
        .last()
        .map_or(trace.samples.last()?.t, |e| e.t());
    let duration = end - first.t;
    if trace.samples.len() < 2 || duration.is_nan() || duration <= 0.0 {
        return None;
    }
    let total: f64 = trace
        .samples
        .windows(2)
        .map(|w| match (w[1].joints, w[0].joints) {
            (Some(b), Some(a)) => b
                .iter()
                .zip(&a)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max),
            _ => (w[1].action - w[0].action).abs(),
        })
        .sum();
    total.is_finite().then_some(total / duration)
}

/// Median, mean and 90th percentile of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub median: f64,
    pub mean: f64,
    pub p90: f64,
}

impl Stats {
    /// `None` for an empty set. Percentiles interpolate linearly between order
    /// statistics (numpy's default), so Python recomputes them exactly.
    pub fn of(values: &[f64]) -> Option<Stats> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Some(Stats {
            median: percentile(&v, 50.0),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p90: percentile(&v, 90.0),
        })
    }
}

/// Linear-interpolation percentile of sorted, non-empty `v`.
fn percentile(v: &[f64], q: f64) -> f64 {
    let pos = q / 100.0 * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// One controller's row of Table 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table2 {
    pub controller: String,
    /// The task the episodes were drawn from: `nominal` or `randomized`.
    #[serde(default = "nominal")]
    pub task: String,
    /// Episodes without a push.
    pub episodes: usize,
    /// Fraction of the unpushed episodes that recovered.
    pub success_rate: f64,
    /// Episodes (pushed or not) that ended on unstable physics.
    pub unstable_episodes: usize,
    pub adjustment_time_s: Option<Stats>,
    pub swing_periods: Option<Stats>,
    /// Pushed minus unpushed adjustment time, over seeds where both recovered.
    pub push_adjustment_time_s: Option<Stats>,
    /// Fraction of the pushed episodes that recovered (null without pushed episodes).
    pub push_success_rate: Option<f64>,
    pub push_tolerance_n: Option<f64>,
    pub push_tolerance_rel: Option<f64>,
    /// Actuator energy per unpushed episode (J, [`actuator_energy_j`]).
    #[serde(default)]
    pub actuator_energy_j: Option<Stats>,
    /// Peak hip torque per unpushed episode (N·m, [`peak_hip_torque_nm`]).
    #[serde(default)]
    pub peak_hip_torque_nm: Option<Stats>,
    /// Action rate per unpushed episode (per s, [`action_rate_per_s`]).
    #[serde(default)]
    pub action_rate_per_s: Option<Stats>,
    /// The worst-case push tolerance (`eval --tolerance worst`), with its curve over push time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst_tolerance: Option<WorstTolerance>,
    /// On the terrain task: the row of each terrain kind's episodes alone,
    /// by kind name (`rough`, `stones`, `stairs`, `slope`; kinds no episode
    /// drew are left out). Empty on the other tasks and inside these rows.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub by_terrain: BTreeMap<String, Table2>,
}

/// The tolerated force of one push start time, for both directions (N).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TolerancePoint {
    /// Push start (s).
    pub t_s: f64,
    /// Largest tolerated push along +y (N).
    pub positive_n: f64,
    /// Largest tolerated push along −y (N, as a magnitude).
    pub negative_n: f64,
}

/// The worst-case disturbance search's settings (`eval --tolerance worst`),
/// kept with its result so a log says how coarse its figure is. The defaults
/// are in `eval`, beside the search's other constants.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorstSearch {
    /// Push start times are 0, step, 2·step, ... while a push can still act (s).
    pub step_s: f64,
    /// Bisection resolution of every point of the curve (N).
    pub resolution_n: f64,
    /// Largest force tried (N).
    pub max_n: f64,
}

/// The result of the worst-case search: the tolerated force at the worst push
/// time and direction, the settings of the search, and the whole curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorstTolerance {
    /// The smallest tolerated force over all push times and both directions (N).
    pub force_n: f64,
    /// When that push starts (s).
    pub time_s: f64,
    /// +1 for a push along +y, −1 along −y.
    pub direction: f64,
    /// How the search was run.
    pub search: WorstSearch,
    /// Tolerated force per push time.
    pub curve: Vec<TolerancePoint>,
}

/// Table 2 from a batch of traces: the unpushed ones give the times, pairs of
/// pushed/unpushed traces with the same seed give the push adjustment time.
pub fn table2(controller: &str, traces: &[Trace], push_tolerance_n: Option<f64>) -> Table2 {
    let all: Vec<&Trace> = traces.iter().collect();
    Table2 {
        by_terrain: by_terrain(controller, &all),
        ..row(controller, &all, push_tolerance_n)
    }
}

/// [`table2`] of `traces` without the per-terrain rows.
fn row(controller: &str, traces: &[&Trace], push_tolerance_n: Option<f64>) -> Table2 {
    let (pushed, plain): (Vec<&Trace>, Vec<&Trace>) = traces.iter().partition(|t| t.push.is_some());
    let times: Vec<f64> = plain.iter().filter_map(|t| adjustment_time_s(t)).collect();
    let periods: Vec<f64> = plain
        .iter()
        .filter(|t| t.recovered_since().is_some())
        .filter_map(|t| swing_periods(t))
        .collect();
    let push_delta: Vec<f64> = pushed
        .iter()
        .filter_map(|p| {
            let base = plain.iter().find(|t| t.seed == p.seed)?;
            Some(adjustment_time_s(p)? - adjustment_time_s(base)?)
        })
        .collect();
    let rate = |set: &[&Trace]| {
        set.iter().filter(|t| t.recovered_since().is_some()).count() as f64
            / set.len().max(1) as f64
    };
    let per_episode = |f: fn(&Trace) -> Option<f64>| {
        Stats::of(&plain.iter().filter_map(|t| f(t)).collect::<Vec<_>>())
    };
    Table2 {
        controller: controller.to_string(),
        task: nominal(),
        episodes: plain.len(),
        success_rate: rate(&plain),
        unstable_episodes: traces.iter().filter(|t| t.unstable()).count(),
        adjustment_time_s: Stats::of(&times),
        swing_periods: Stats::of(&periods),
        push_adjustment_time_s: Stats::of(&push_delta),
        push_success_rate: (!pushed.is_empty()).then(|| rate(&pushed)),
        push_tolerance_n,
        push_tolerance_rel: None,
        actuator_energy_j: per_episode(actuator_energy_j),
        peak_hip_torque_nm: per_episode(peak_hip_torque_nm),
        action_rate_per_s: per_episode(action_rate_per_s),
        worst_tolerance: None,
        by_terrain: BTreeMap::new(),
    }
}

/// [`table2`] of each terrain kind's traces (the pushed ones with them), by
/// kind name; empty when no trace has a ground.
fn by_terrain(controller: &str, traces: &[&Trace]) -> BTreeMap<String, Table2> {
    let mut kinds: BTreeMap<String, Vec<&Trace>> = BTreeMap::new();
    for &t in traces {
        if let Some(g) = &t.ground {
            kinds
                .entry(g.kind().name().to_string())
                .or_default()
                .push(t);
        }
    }
    kinds
        .into_iter()
        .map(|(kind, traces)| {
            let r = Table2 {
                // Only the terrain task draws grounds.
                task: "terrain".into(),
                ..row(controller, &traces, None)
            };
            (kind, r)
        })
        .collect()
}

/// The task name of rows without one (written before the randomized task existed).
fn nominal() -> String {
    "nominal".into()
}

/// The paper's Table 2 (PID, LQR, DDPG), for reference columns.
pub fn paper_table2() -> [(&'static str, f64, f64, f64, f64); 3] {
    // (controller, adjustment time s, swing periods, push adjustment time s, tolerance rel)
    [
        ("pid", 10.0, 4.0, 0.5, 0.01),
        ("lqr", 7.2, 4.0, 0.0, 0.01),
        ("ddpg", 2.25, 2.0, 0.3, 1.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Observation, Push};
    use crate::rollout::{Event, Sample};

    fn trace(seed: u64, push: Option<Push>, phi: impl Fn(f64) -> f64, since: Option<f64>) -> Trace {
        let dt = 0.02;
        // Leg chatter on the rate: must not count as rocking.
        let phi = move |t: f64| phi(t) + 0.003 * (2.0 * std::f64::consts::TAU * 3.0 * t).sin();
        let samples = (0..1000)
            .map(|i| {
                let t = i as f64 * dt;
                let rate = (phi(t + 1e-6) - phi(t - 1e-6)) / 2e-6;
                Sample {
                    t,
                    obs: Observation {
                        phi: phi(t),
                        phi_dot: rate,
                        ..Observation::default()
                    },
                    action: 0.0,
                    joints: None,
                    reward: 0.0,
                    actuator_energy_j: 0.0,
                    peak_hip_torque_nm: 0.0,
                }
            })
            .collect();
        Trace {
            episode: 0,
            seed,
            edge_angle: 1.0,
            push,
            samples,
            events: since
                .map(|s| {
                    vec![Event::Recovered {
                        t: s + 0.5,
                        since: s,
                    }]
                })
                .unwrap_or_default(),
            poses: Vec::new(),
            ground: None,
        }
    }

    #[test]
    fn growing_sine_counts_its_periods_before_the_edge() {
        // Amplitude 0.1·t with period 2 s crosses |φ| = 1 between t = 10 and 11:
        // turning points at t = 0.5, 1.5, ... < 10.5 → 10 sign changes → 5 periods.
        use std::f64::consts::PI;
        let tr = trace(0, None, |t| 0.1 * t * (PI * t).sin(), Some(12.0));
        // Counted independently: sign changes of the chatter-free rate
        // d/dt (0.1·t·sin πt) at the samples before |φ| first exceeds 1.
        let first_over = tr.samples.iter().find(|s| s.obs.phi.abs() > 1.0).unwrap().t;
        let rate = |t: f64| 0.1 * (PI * t).sin() + 0.1 * PI * t * (PI * t).cos();
        let times: Vec<f64> = tr
            .samples
            .iter()
            .map(|s| s.t)
            .filter(|&t| t < first_over)
            .collect();
        let changes = times
            .windows(2)
            .filter(|w| rate(w[0]).signum() != rate(w[1]).signum())
            .count();
        assert_eq!(changes, 10);
        assert_eq!(swing_periods(&tr), Some(changes as f64 / 2.0));
        assert_eq!(adjustment_time_s(&tr), Some(12.0));
    }

    #[test]
    fn decaying_sine_never_flips_and_gives_null_times() {
        let tr = trace(
            0,
            None,
            |t| 0.5 * (-0.1 * t).exp() * (std::f64::consts::PI * t).sin(),
            None,
        );
        assert_eq!(swing_periods(&tr), None);
        assert_eq!(adjustment_time_s(&tr), None);
        let row = table2("x", &[tr], None);
        assert_eq!(row.success_rate, 0.0);
        assert_eq!(row.adjustment_time_s, None);
        assert_eq!(row.swing_periods, None);
        let json = serde_json::to_value(&row).unwrap();
        assert!(json["adjustment_time_s"].is_null());
    }

    #[test]
    fn stats_and_push_pairs() {
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 2.5);
        assert!((s.p90 - 3.7).abs() < 1e-12);
        assert_eq!(Stats::of(&[]), None);
        let fast = |t: f64| 0.3 * t * (std::f64::consts::PI * t).sin();
        let p = Some(Push::standard());
        let traces = [
            trace(1, None, fast, Some(6.0)),
            trace(2, None, fast, Some(8.0)),
            trace(1, p, fast, Some(6.5)),
            trace(2, p, fast, None),
        ];
        let row = table2("x", &traces, Some(12.5));
        assert_eq!(row.episodes, 2);
        assert_eq!(row.success_rate, 1.0);
        assert_eq!(row.push_success_rate, Some(0.5));
        assert_eq!(row.adjustment_time_s.unwrap().median, 7.0);
        let d = row.push_adjustment_time_s.unwrap();
        assert!((d.median - 0.5).abs() < 1e-12);
        assert_eq!(row.push_tolerance_n, Some(12.5));
    }
}
