//! The tasks by name. A task is a value of [`Task`]: its name (on the command
//! line, in logs, in JSON and in Python) and the [`EnvConfig`] it runs with.
//! Adding a task takes this file: a variant, its entry in [`Task::ALL`], its
//! name, and its config (with any new part of the world it needs in a file of
//! its own beside this one, as `randomized.rs` is).

use super::config::EnvConfig;
use serde::{Deserialize, Serialize};

/// The tasks: `nominal` (one pose with tiny noise, flat ground, the exact
/// model; Table 2's task), `randomized` (`docs/task.md`, "The randomized
/// task") and `terrain` (the randomized task on generated ground instead of
/// the plane, on the terrain model: "The terrain task").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    #[default]
    Nominal,
    Randomized,
    Terrain,
}

impl Task {
    /// Every task, in the order `--help` lists them.
    pub const ALL: [Task; 3] = [Task::Nominal, Task::Randomized, Task::Terrain];

    /// The name on the command line, in logs, in JSON and in Python.
    pub fn name(self) -> &'static str {
        match self {
            Task::Nominal => "nominal",
            Task::Randomized => "randomized",
            Task::Terrain => "terrain",
        }
    }

    /// The task called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Task> {
        Task::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The environment of this task: the default config, with the default
    /// [`super::Randomization`] for `randomized`, and for `terrain` the
    /// default [`super::terrain::Terrain`] with [`super::terrain::randomization`].
    pub fn config(self) -> EnvConfig {
        EnvConfig::default().with_task(self)
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl EnvConfig {
    /// Which task this config is.
    pub fn task(&self) -> Task {
        if self.terrain.is_some() {
            Task::Terrain
        } else if self.randomization.is_some() {
            Task::Randomized
        } else {
            Task::Nominal
        }
    }

    /// This config on `task`: keeps its randomization (and terrain) ranges
    /// if it has some and `task` uses them, takes the task's defaults if it
    /// has none.
    pub fn with_task(self, task: Task) -> EnvConfig {
        let (randomization, terrain) = match task {
            Task::Nominal => (None, None),
            Task::Randomized => (Some(self.randomization.unwrap_or_default()), None),
            Task::Terrain => (
                Some(
                    self.randomization
                        .unwrap_or_else(super::terrain::randomization),
                ),
                Some(self.terrain.unwrap_or_default()),
            ),
        };
        EnvConfig {
            randomization,
            terrain,
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_is_found_by_its_name_and_is_its_config() {
        for task in Task::ALL {
            assert_eq!(Task::from_name(task.name()), Some(task));
            assert_eq!(task.config().task(), task);
            assert_eq!(serde_json::to_value(task).unwrap(), task.name());
        }
        assert_eq!(Task::from_name("flat"), None);
    }
}
