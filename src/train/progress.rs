//! Where a run is besides the learner's state: its episodes, its validations
//! and their best score, its restarts — kept in the checkpoint, written to
//! `validation.json`.

use super::config::{Config, Schedule};
use crate::ddpg::Counters;
use crate::log::TrainEpisode;
use serde::{Deserialize, Serialize};

/// Validation success rate from which a run counts as solved (usable).
pub const SOLVED: f64 = 0.95;

/// Validation success rate from which a run can be done ([`Schedule::stop_when_done`]).
pub const DONE_SUCCESS: f64 = 0.99;

/// Relative shortening of the best median adjustment time that still counts
/// as progress ([`Schedule::stop_when_done`]).
pub const DONE_IMPROVEMENT: f64 = 0.01;

/// How well the current actor did on the validation seeds: the run keeps the
/// actor of the best score as its policy. Better means a higher success
/// rate; at equal success a shorter median adjustment time (any beats none);
/// at equal success and median (e.g. while nothing recovers yet) a higher
/// mean return.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Score {
    pub success_rate: f64,
    /// Median adjustment time of the recovered episodes (s), if any recovered.
    pub median_s: Option<f64>,
    /// Mean undiscounted return over the validation episodes.
    pub mean_return: f64,
}

impl Score {
    /// This score is strictly better than `other` (see [`Score`]).
    pub fn beats(&self, other: &Score) -> bool {
        use std::cmp::Ordering::{Equal, Greater, Less};
        let median = match (self.median_s, other.median_s) {
            (Some(a), Some(b)) => b.partial_cmp(&a),
            (Some(_), None) => Some(Greater),
            (None, Some(_)) => Some(Less),
            (None, None) => Some(Equal),
        };
        match self.success_rate.partial_cmp(&other.success_rate) {
            Some(Equal) => match median {
                Some(Equal) => self.mean_return > other.mean_return,
                m => m == Some(Greater),
            },
            s => s == Some(Greater),
        }
    }
}

/// A [`Score`] as checkpoints hold it: as earlier versions wrote it,
/// (success rate, −median or −1e9 when nothing recovered, mean return), or
/// named. The tuple is tried first: serde would read a three-number array
/// as a `Score` too, with −1e9 for a median.
#[derive(Deserialize)]
#[serde(untagged)]
enum StoredScore {
    Tuple(f64, f64, f64),
    Named(Score),
}

/// Reads [`Progress::best`] of any version.
fn score_of_any_version<'de, D>(d: D) -> std::result::Result<Option<Score>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    Ok(Option::<StoredScore>::deserialize(d)?.map(|s| match s {
        StoredScore::Named(s) => s,
        StoredScore::Tuple(success_rate, minus_median, mean_return) => Score {
            success_rate,
            median_s: (minus_median != -1e9).then_some(-minus_median),
            mean_return,
        },
    }))
}

/// Where a run is: the training state is the [`crate::ddpg::Agent`]; this
/// is the rest, kept in the checkpoint's `extra`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(super) struct Progress {
    /// Every finished training episode, re-logged on resume.
    pub(super) history: Vec<TrainEpisode>,
    /// The best validation so far.
    #[serde(default, deserialize_with = "score_of_any_version")]
    pub(super) best: Option<Score>,
    /// Success rate of the latest validation.
    pub(super) last_eval: Option<f64>,
    /// The configuration the checkpoint was made under (to notice an edited
    /// config.json on resume).
    #[serde(default, deserialize_with = "super::config::config_of_any_version")]
    pub(super) config: Option<Config>,
    /// Validation rollouts in train.mcap at the checkpoint, and the log time
    /// (ns) where the next one goes: a resumed log copies those.
    #[serde(default)]
    pub(super) log_rollouts: Option<(usize, u64)>,
    /// Every validation so far, also written to `validation.json`.
    #[serde(default)]
    pub(super) validations: Vec<Validation>,
    /// Every restart so far, also written to `validation.json`.
    #[serde(default)]
    pub(super) restarts: Vec<Restart>,
    /// Wall-clock seconds of training (episodes and validations) before this
    /// process took the run over (the sum over earlier processes of a resumed run).
    #[serde(default)]
    pub(super) wall_s: f64,
    /// Env steps at which the stopping rule ended the run
    /// ([`Schedule::stop_when_done`]); a resumption trains on without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) done_at: Option<u64>,
}

/// One validation of a run: the current actor on the validation seeds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Validation {
    /// Env steps trained when it was made (all attempts together).
    pub env_steps: u64,
    /// Restarts made before it (0: the first attempt).
    pub attempt: u64,
    pub success_rate: f64,
    /// Median adjustment time of the recovered episodes (s), if any recovered.
    pub median_s: Option<f64>,
    /// Wall-clock seconds of training so far (not reproducible: a timing).
    pub wall_s: f64,
}

/// A restart of a run that had found no recovery (see [`Schedule::restart_after`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Restart {
    /// Env steps at which the new attempt began.
    pub env_steps: u64,
    /// Why the attempt was given up.
    pub why: String,
    /// Seed of the new attempt's agent (`ddpg::restart_seed`).
    pub seed: u64,
}

/// What `validation.json` holds: a run's learning curve on the validation
/// seeds, its restarts, and when it first validated at ≥ [`SOLVED`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ValidationFile {
    pub validations: Vec<Validation>,
    pub restarts: Vec<Restart>,
    /// Env steps of the first validation with success ≥ [`SOLVED`] (time to solve).
    pub solved_at_env_steps: Option<u64>,
    /// Wall-clock seconds of training at that validation.
    pub solved_at_wall_s: Option<f64>,
    /// Wall-clock seconds of the run so far, all processes of a resumed run
    /// together (at the end: training, validations and the final evaluation).
    pub wall_s: f64,
    /// Env steps at which the run stopped because it was done
    /// ([`Schedule::stop_when_done`]; absent if it never did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub done_at_env_steps: Option<u64>,
}

/// The best of `validations` by success rate, then by the shorter median
/// adjustment time (any beats none): (success rate, median) — the order of
/// [`Score`] without the mean return.
fn best_of(validations: &[Validation]) -> Option<(f64, Option<f64>)> {
    let key = |v: &Validation| Score {
        success_rate: v.success_rate,
        median_s: v.median_s,
        mean_return: 0.0,
    };
    validations
        .iter()
        .map(key)
        .reduce(|best, s| if s.beats(&best) { s } else { best })
        .map(|s| (s.success_rate, s.median_s))
}

impl Progress {
    /// The contents of `validation.json`.
    pub(super) fn validation_file(&self) -> ValidationFile {
        let solved = self.validations.iter().find(|v| v.success_rate >= SOLVED);
        ValidationFile {
            validations: self.validations.clone(),
            restarts: self.restarts.clone(),
            solved_at_env_steps: solved.map(|v| v.env_steps),
            solved_at_wall_s: solved.map(|v| v.wall_s),
            wall_s: self.wall_s,
            done_at_env_steps: self.done_at,
        }
    }

    /// Whether the run is done by the rule of [`Schedule::stop_when_done`]
    /// with `last` validations (0: never): the best of the validations before
    /// the last `last` recovered at least [`DONE_SUCCESS`], and the best of all
    /// is no better in success and less than [`DONE_IMPROVEMENT`] shorter in
    /// median adjustment time.
    pub(super) fn is_done(&self, last: usize) -> bool {
        let n = self.validations.len();
        if last == 0 || n <= last {
            return false;
        }
        let (Some((then, Some(then_median))), Some((now, Some(now_median)))) = (
            best_of(&self.validations[..n - last]),
            best_of(&self.validations),
        ) else {
            return false;
        };
        then >= DONE_SUCCESS && now <= then && now_median > (1.0 - DONE_IMPROVEMENT) * then_median
    }

    /// Why the current attempt should be given up, if it should (see
    /// [`Schedule::restart_after`]; `warmup_steps` is the learner's). Checked
    /// when the episode that just ended (from `before` to `c.env_steps` env
    /// steps) crossed a multiple k of `s.restart_after` steps into the
    /// attempt, and only while another attempt would get past its warm-up. At
    /// k = 1: no validation of the attempt recovered anything and fewer than
    /// `s.restart_min_recovered` of its training episodes after its warm-up
    /// recovered (a noise-only warm-up episode from a reference start near
    /// upright can recover by luck). At k ≥ 2: no validation of the attempt
    /// reached `s.restart_min_success`.
    pub(super) fn should_restart(
        &self,
        s: &Schedule,
        warmup_steps: u64,
        c: &Counters,
        before: u64,
    ) -> Option<String> {
        if s.restart_after == 0
            || c.restarts >= s.max_restarts
            || s.steps.saturating_sub(c.env_steps) <= warmup_steps
        {
            return None;
        }
        let k = (c.env_steps - c.attempt_start) / s.restart_after;
        if k == 0 || k == before.saturating_sub(c.attempt_start) / s.restart_after {
            return None;
        }
        let best = self
            .validations
            .iter()
            .filter(|v| v.attempt == c.restarts)
            .map(|v| v.success_rate)
            .fold(0.0, f64::max);
        if k >= 2 {
            return (s.restart_min_success > 0.0 && best < s.restart_min_success).then(|| {
                format!(
                    "its best validation recovered {:.0} % (< {:.0} %) in {} steps",
                    100.0 * best,
                    100.0 * s.restart_min_success,
                    c.env_steps - c.attempt_start
                )
            });
        }
        let recovered = self
            .history
            .iter()
            .filter(|e| e.env_steps > c.attempt_start + warmup_steps && e.recovered)
            .count();
        (best == 0.0 && recovered < s.restart_min_recovered).then(|| {
            format!(
                "{recovered} recovered training episodes after the warm-up and no successful validation in {} steps",
                c.env_steps - c.attempt_start
            )
        })
    }

    /// The progress bar's message: recent return, recent and validated success.
    pub(super) fn status(&self, episodes: u64) -> String {
        let recent = &self.history[self.history.len().saturating_sub(20)..];
        let n = recent.len().max(1) as f64;
        let ret = recent.iter().map(|e| e.ret).sum::<f64>() / n;
        let ok = recent.iter().filter(|e| e.recovered).count() as f64 / n;
        let val = self
            .last_eval
            .map_or("-".into(), |v| format!("{:.0} %", 100.0 * v));
        format!(
            "ep {episodes} | return {ret:.1} | recovered {:.0} % | validation {val}",
            100.0 * ok
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(success_rate: f64, median_s: Option<f64>, mean_return: f64) -> Score {
        Score {
            success_rate,
            median_s,
            mean_return,
        }
    }

    #[test]
    fn success_then_speed_then_return() {
        let none = score(0.0, None, -150.0);
        assert!(score(0.0, None, -140.0).beats(&none));
        assert!(!none.beats(&none));
        assert!(score(0.05, Some(9.0), -190.0).beats(&none));
        let fast = score(0.5, Some(5.0), -100.0);
        assert!(fast.beats(&score(0.5, Some(6.0), 0.0)));
        assert!(!score(0.5, Some(6.0), 0.0).beats(&fast));
        assert!(score(0.6, Some(9.0), -150.0).beats(&fast));
        assert!(score(0.5, Some(5.0), -90.0).beats(&fast));
    }

    #[test]
    fn a_run_is_done_when_its_best_validation_has_stopped_improving() {
        let v = |success_rate: f64, median_s: Option<f64>| Validation {
            env_steps: 0,
            attempt: 0,
            success_rate,
            median_s,
            wall_s: 0.0,
        };
        let progress = |vs: Vec<Validation>| Progress {
            validations: vs,
            ..Progress::default()
        };
        // 100 % at 5.0 s, then two validations no better by 1 %: done with 2, not with 3.
        let flat = progress(vec![
            v(0.5, Some(6.0)),
            v(1.0, Some(5.0)),
            v(1.0, Some(4.96)),
            v(0.9, Some(4.0)),
        ]);
        assert!(flat.is_done(2));
        assert!(!flat.is_done(3));
        assert!(!flat.is_done(0), "0 turns the rule off");
        // A 1 % shorter median within the window is progress.
        let faster = progress(vec![
            v(1.0, Some(5.0)),
            v(1.0, Some(4.95)),
            v(1.0, Some(5.1)),
        ]);
        assert!(!faster.is_done(2));
        assert!(faster.is_done(1));
        // Below 99 % before the window: not done, however flat.
        let short = progress(vec![
            v(0.95, Some(5.0)),
            v(0.95, Some(5.0)),
            v(0.95, Some(5.0)),
        ]);
        assert!(!short.is_done(1));
        // A higher success rate within the window is progress too.
        let more = progress(vec![v(0.99, Some(5.0)), v(1.0, Some(5.2))]);
        assert!(!more.is_done(1));
        // Too few validations for the window.
        assert!(!progress(vec![v(1.0, Some(5.0))]).is_done(1));
    }

    #[test]
    fn scores_of_earlier_checkpoints_read_as_named_ones() {
        let read = |json: serde_json::Value| -> Option<Score> {
            let p: Progress = serde_json::from_value(serde_json::json!({
                "history": [], "best": json, "last_eval": null
            }))
            .unwrap();
            p.best
        };
        assert_eq!(
            read(serde_json::json!([0.0, -1e9, -150.5])),
            Some(score(0.0, None, -150.5))
        );
        assert_eq!(
            read(serde_json::json!([0.25, -4.5, -90.0])),
            Some(score(0.25, Some(4.5), -90.0))
        );
        let named = score(1.0, Some(4.6), 12.0);
        assert_eq!(read(serde_json::to_value(named).unwrap()), Some(named));
        assert_eq!(read(serde_json::Value::Null), None);
    }

    #[test]
    fn episodes_of_earlier_checkpoints_read_too() {
        let old = serde_json::json!({
            "episode": 3, "env_steps": 4000, "ret": -12.5, "length": 1000,
            "recovered": true, "critic_loss": null, "actor_loss": 0.5, "steps_per_s": 900.0
        });
        let e: TrainEpisode = serde_json::from_value(old).unwrap();
        assert_eq!(
            (e.ret, e.critic_loss, e.actor_loss),
            (-12.5, None, Some(0.5))
        );
    }
}
