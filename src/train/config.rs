//! What defines a training run: the learner's hyperparameters ([`Hyper`]),
//! the run's [`Schedule`] (how long it trains, when it validates, where its
//! episodes start, when it restarts), the environments, the seeds — all of
//! it written to the run's `config.json`.

use crate::ddpg::{Hyper, WarmSource};
use crate::env::{ActionMode, EnvConfig, ResetNoise, Task};
use crate::error::{Error, Result};
use crate::rundir::{check_threads, MAX_EPISODES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

crate::settings! {
    /// The schedule of a training run: everything about it that is not the
    /// learning algorithm. The defaults are `shellflip train`'s (`docs/ddpg.md`).
    pub struct Schedule {
        /// Environment steps to train for (the run ends at the first episode end past it).
        pub steps: u64 = 250_000,
        /// Fraction of training episodes that start from a wide random roll (exploring starts).
        pub wide_start_fraction: f64 = 0.0,
        /// Half-width of the roll angle of a wide start (rad).
        pub wide_roll: f64 = 1.3,
        /// Half-width of the roll rate of a wide start (rad/s).
        pub wide_roll_rate: f64 = 3.0,
        /// Half-width of the hip angles of a wide start (rad).
        pub wide_leg: f64 = 0.5,
        /// Fraction of training episodes that start from a state on a scripted
        /// recovery (reference state initialization; the scripted swing only
        /// supplies start states, never actions).
        pub reference_start_fraction: f64 = 0.5,
        /// Scripted recoveries whose states serve as reference starts.
        pub reference_episodes: usize = 10,
        /// Environment steps between two evaluations on the validation seeds; the
        /// best evaluated actor is the run's policy.
        pub eval_every: u64 = 10_000,
        /// Episodes per validation evaluation (seeds disjoint from training and from eval.json's).
        pub eval_episodes: usize = 20,
        /// Environment steps into an attempt after which a run that has found no
        /// recovery (no validation succeeded and fewer than `restart_min_recovered`
        /// training episodes after the warm-up recovered) starts afresh: new
        /// weights, empty replay, a new warm-up, all from a seed derived from the
        /// run's seed and the restart's number; at every further multiple of it,
        /// an attempt none of whose validations reached `restart_min_success`
        /// (if above 0) starts afresh too. The step budget (`steps`) is shared by all attempts,
        /// and the run's policy is the best validated actor of any attempt.
        /// 0: never restart.
        pub restart_after: u64 = 50_000,
        /// Recovered training episodes (after the warm-up) an attempt needs by
        /// `restart_after` steps, unless a validation succeeded, to be kept.
        pub restart_min_recovered: usize = 2,
        /// Validation success an attempt must have reached by each further
        /// multiple of `restart_after` steps to be kept (0: no further checks).
        pub restart_min_success: f64 = 0.0,
        /// Most restarts a run makes.
        pub max_restarts: u64 = 3,
        /// The task to train and validate on: `nominal` or `randomized` (`docs/task.md`).
        #[serde(default)]
        pub task: Task = Task::Nominal,
        /// Weight of the reward's action-rate penalty per unit of |a_k − a_(k−1)|
        /// (0: none; `docs/model.md`).
        #[serde(default)]
        pub action_rate_penalty: f64 = 0.0,
        /// Stop the run when it is done (0: never): once the best validation
        /// so far recovered at least 99 % and the best validation's median
        /// adjustment time has not improved by 1 % or more over the last this
        /// many validations. The run then ends as at its last step (final
        /// evaluation, eval.json, checkpoint); resuming it trains on to `steps`
        /// without the rule, exactly as if it had not stopped.
        #[serde(default, skip_serializing_if = "crate::settings::is_zero")]
        pub stop_when_done: usize = 0,
        /// What the policy commands: `swing` (the paper's one number, all hips
        /// together) or `joints` (a servo target for each of the eight motors;
        /// `docs/task.md`).
        #[serde(default, skip_serializing_if = "ActionMode::is_swing")]
        pub action: ActionMode = ActionMode::Swing,
    }
}

/// A task as a setting: its name.
impl crate::settings::Value for Task {
    const KIND: crate::settings::Kind = crate::settings::Kind::Choice;
    fn parse(text: &str) -> std::result::Result<Self, String> {
        serde_json::from_value(serde_json::Value::String(text.to_string()))
            .map_err(|e| e.to_string())
    }
    fn show(&self) -> String {
        self.name().to_string()
    }
    fn choices() -> Vec<&'static str> {
        Task::ALL.map(Task::name).to_vec()
    }
}

/// An action mode as a setting: its name.
impl crate::settings::Value for ActionMode {
    const KIND: crate::settings::Kind = crate::settings::Kind::Choice;
    fn parse(text: &str) -> std::result::Result<Self, String> {
        ActionMode::from_name(text).ok_or_else(|| {
            format!(
                "unknown action mode `{text}` (one of: {})",
                ActionMode::ALL.map(ActionMode::name).join(", ")
            )
        })
    }
    fn show(&self) -> String {
        self.name().to_string()
    }
    fn choices() -> Vec<&'static str> {
        ActionMode::ALL.map(ActionMode::name).to_vec()
    }
}

impl Schedule {
    /// A one-line error if the schedule cannot run with the learner `hyper`:
    /// [`ErrorKind::Invalid`] naming the refused fields (the command line
    /// names their flags).
    ///
    /// [`ErrorKind::Invalid`]: crate::error::ErrorKind::Invalid
    pub fn validate(&self, hyper: &Hyper) -> Result<()> {
        let bad = |settings: &[&'static str], what: &str| {
            Err(Error::invalid(
                settings,
                format!("invalid hyperparameter: {what}"),
            ))
        };
        if self.steps > 1_000_000_000 {
            return bad(&["steps"], "`steps` must be at most 1000000000");
        }
        if self.reference_episodes > 1_000 {
            return bad(
                &["reference_episodes"],
                "`reference_episodes` must be at most 1000",
            );
        }
        if self.eval_every == 0 || self.eval_episodes == 0 {
            return bad(
                &["eval_every", "eval_episodes"],
                "`eval_every` and `eval_episodes` must be at least 1",
            );
        }
        if self.eval_episodes > MAX_EPISODES {
            return bad(
                &["eval_episodes"],
                &format!("`eval_episodes` must be at most {MAX_EPISODES}"),
            );
        }
        if !(0.0..=1.0).contains(&self.wide_start_fraction)
            || !(0.0..=1.0).contains(&self.reference_start_fraction)
            || self.wide_start_fraction + self.reference_start_fraction > 1.0
        {
            return bad(
                &["wide_start_fraction", "reference_start_fraction"],
                "`wide_start_fraction` and `reference_start_fraction` must be in [0, 1] and sum to at most 1",
            );
        }
        // The env's reward weight `action_rate`: the bound of every reward weight.
        let max = crate::env::reward::MAX_WEIGHT;
        if !(self.action_rate_penalty.is_finite()
            && (0.0..=max).contains(&self.action_rate_penalty))
        {
            return bad(
                &["action_rate_penalty"],
                &format!("`action_rate_penalty` must be from 0 to {max}"),
            );
        }
        if self.stop_when_done > 1_000 {
            return bad(
                &["stop_when_done"],
                "`stop_when_done` must be at most 1000 validations",
            );
        }
        if !(0.0..=1.0).contains(&self.restart_min_success) {
            return bad(
                &["restart_min_success"],
                "`restart_min_success` must be in [0, 1]",
            );
        }
        if self.restart_after > 0 && self.restart_after <= hyper.warmup_steps {
            return bad(
                &["restart_after", "warmup_steps"],
                "`restart_after` must be 0 (never) or more than `warmup_steps`",
            );
        }
        if self.reference_start_fraction > 0.0 && self.reference_episodes == 0 {
            return bad(
                &["reference_start_fraction", "reference_episodes"],
                "`reference_start_fraction` needs `reference_episodes` of at least 1",
            );
        }
        let negative = crate::settings::first_negative(&[
            ("wide_roll", self.wide_roll),
            ("wide_roll_rate", self.wide_roll_rate),
            ("wide_leg", self.wide_leg),
        ]);
        if let Some(name) = negative {
            return bad(
                &[name],
                &format!("`{name}` (a width of a wide start) must be finite and at least 0"),
            );
        }
        Ok(())
    }
}

/// What defines a run besides the model: written to `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// `shellflip` version that made the run.
    pub program: String,
    pub mjcf: PathBuf,
    pub mjcf_sha256: String,
    pub seed: u64,
    /// Torch intra-op threads of the updates.
    pub threads: usize,
    /// The learner's hyperparameters.
    pub hyper: Hyper,
    /// The run's schedule. Files written before it had its own object kept
    /// its fields in `hyper` ([`Config::from_json`] reads both).
    pub schedule: Schedule,
    /// Environment of the plain training episodes and of every evaluation.
    pub env: EnvConfig,
    /// Environment of the wide-start training episodes (only the reset noise differs).
    pub env_wide: EnvConfig,
    pub final_episodes: usize,
    pub final_seed: u64,
    /// The run whose networks this one started from (`train --init-from`);
    /// absent: drawn from the seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<InitFrom>,
}

/// A warm start's record in config.json: the source run's directory and its
/// checkpoint as it was read. Resuming a run that has no checkpoint of its
/// own yet starts from that file again, and refuses it if it has changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitFrom {
    /// The source run's directory (absolute).
    pub run: PathBuf,
    #[serde(flatten)]
    pub checkpoint: WarmSource,
}

impl Config {
    /// The configuration of a new run.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mjcf: &Path,
        mjcf_text: &str,
        seed: u64,
        threads: usize,
        hyper: Hyper,
        schedule: Schedule,
        final_episodes: usize,
        final_seed: u64,
    ) -> Config {
        let mut env = schedule.task.config();
        env.reward.action_rate = schedule.action_rate_penalty;
        env.action = schedule.action;
        let env_wide = EnvConfig {
            reset_noise: ResetNoise {
                roll: schedule.wide_roll,
                roll_rate: schedule.wide_roll_rate,
                leg: schedule.wide_leg,
            },
            ..env
        };
        Config {
            program: format!("shellflip {}", env!("CARGO_PKG_VERSION")),
            mjcf: mjcf.to_path_buf(),
            mjcf_sha256: crate::rundir::sha256_hex(mjcf_text.as_bytes()),
            seed,
            threads,
            hyper,
            schedule,
            env,
            env_wide,
            final_episodes,
            final_seed,
            init_from: None,
        }
    }

    /// A configuration from its JSON, as this version writes it or as
    /// earlier ones did (the schedule's fields inside `hyper`).
    pub fn from_json(mut value: serde_json::Value) -> serde_json::Result<Config> {
        if value.get("schedule").is_none() {
            if let Some(hyper) = value.get_mut("hyper").and_then(|h| h.as_object_mut()) {
                let keys = serde_json::to_value(Schedule::default())?;
                let mut schedule = serde_json::Map::new();
                for key in keys.as_object().into_iter().flat_map(|o| o.keys()) {
                    if let Some(v) = hyper.remove(key) {
                        schedule.insert(key.clone(), v);
                    }
                }
                value["schedule"] = serde_json::Value::Object(schedule);
            }
        }
        serde_json::from_value(value)
    }

    /// A one-line error if any value is out of its range, for a model whose
    /// physics timestep is `timestep` (s): checked before anything is allocated.
    pub fn validate(&self, timestep: f64) -> Result<()> {
        check_threads(self.threads, "threads")?;
        if self.final_episodes == 0 || self.final_episodes > MAX_EPISODES {
            return Err(Error::invalid(
                &["final_episodes"],
                format!(
                    "`final_episodes` must be in 1..={MAX_EPISODES}, got {}",
                    self.final_episodes
                ),
            ));
        }
        self.schedule.validate(&self.hyper)?;
        self.hyper.validate()?;
        // The environment's fields are config.json's `env.*`, set by no flag of their own.
        let env = |e: Error| e.rename_settings(|s| format!("`env.{s}`"));
        self.env.validate(timestep).map_err(env)?;
        self.env_wide.validate(timestep).map_err(env)?;
        Ok(())
    }

    /// The configuration with the training length left out: what must not
    /// change between a run and its resumption.
    fn fixed(&self) -> Config {
        let mut c = self.clone();
        c.schedule.steps = 0;
        c.program = String::new();
        c
    }

    /// The configuration that made the checkpoint is this one (up to the
    /// training length).
    pub fn same_run(&self, other: &Config) -> bool {
        self.fixed() == other.fixed()
    }
}

/// `config.json` of the run in `dir`, parsed (not yet validated against a model).
pub fn read_config(dir: &Path) -> Result<Config> {
    let path = dir.join(crate::rundir::CONFIG);
    let value =
        crate::files::read_json_object(&path, "the run's config", crate::files::MAX_CONFIG_BYTES)?;
    Config::from_json(value).map_err(|e| Error::new(format!("parsing {}: {e}", path.display())))
}

/// A [`Config`] kept in JSON by earlier versions too (the checkpoint's
/// record of the configuration it was made under): read with [`Config::from_json`].
pub(super) fn config_of_any_version<'de, D>(d: D) -> std::result::Result<Option<Config>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let value: Option<serde_json::Value> = Deserialize::deserialize(d)?;
    value
        .map(Config::from_json)
        .transpose()
        .map_err(serde::de::Error::custom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_json_of_the_earlier_shape_reads_the_same() {
        let now = Config::new(
            Path::new("robot.xml"),
            "<mujoco/>",
            7,
            1,
            Hyper {
                gamma: 0.99,
                ..Hyper::default()
            },
            Schedule {
                steps: 1234,
                eval_every: 99,
                ..Schedule::default()
            },
            10,
            0,
        );
        // Earlier versions wrote the schedule's fields inside "hyper".
        let mut old = serde_json::to_value(&now).unwrap();
        let schedule = old["schedule"].as_object().unwrap().clone();
        old.as_object_mut().unwrap().remove("schedule");
        old["hyper"].as_object_mut().unwrap().extend(schedule);
        assert_eq!(old["hyper"]["steps"], 1234);
        assert_eq!(Config::from_json(old).unwrap(), now);
        // This version's own shape round-trips.
        let new = serde_json::to_value(&now).unwrap();
        assert_eq!(Config::from_json(new).unwrap(), now);
    }

    #[test]
    fn a_task_reads_back_from_its_name() {
        use crate::settings::Value;
        for t in [Task::Nominal, Task::Randomized] {
            assert_eq!(Task::parse(&t.show()), Ok(t));
        }
        assert!(Task::parse("upside-down").is_err());
    }

    #[test]
    fn the_schedule_is_checked_against_the_learner() {
        let h = Hyper::default();
        assert!(Schedule::default().validate(&h).is_ok());
        let early = Schedule {
            restart_after: h.warmup_steps,
            ..Schedule::default()
        };
        let err = early.validate(&h).unwrap_err();
        assert_eq!(err.settings(), ["restart_after", "warmup_steps"], "{err}");
        assert!(err.to_string().contains("`restart_after`"), "{err}");
        let never = Schedule {
            eval_every: 0,
            ..Schedule::default()
        };
        assert!(never.validate(&h).is_err());
    }
}
