//! `shellflip._core.Log`: an `eval`-style MCAP log of the episodes a Python
//! program runs on [`PyEnv`]s, written by the same writer as the binary's.

use crate::{exclusive, py_err, PyEnv, ShellflipError, World};
use pyo3::prelude::*;
use serde_json::Value;
use shellflip::env::EnvConfig;
use shellflip::log::{EvalLog, RunInfo};
use shellflip::metrics::table2;
use shellflip::rollout::Trace;
use std::path::PathBuf;

/// An `eval`-style MCAP log of episodes run in Python, readable by
/// `shellflip compare` and the offline scripts; written under `<path>.partial`
/// and renamed when [`PyLog::finish`] completes it.
#[pyclass(module = "shellflip._core", name = "Log")]
pub struct PyLog {
    writer: Option<EvalLog>,
    controller: String,
    traces: Vec<Trace>,
    path: PathBuf,
}

#[pymethods]
impl PyLog {
    /// Starts `path` for episodes of `controller` on `mjcf`; `parameters_json`
    /// (a JSON value) goes into the metadata as the run's parameters.
    #[new]
    fn new(
        mjcf: &str,
        path: PathBuf,
        controller: &str,
        seed: u64,
        parameters_json: &str,
    ) -> PyResult<PyLog> {
        if controller.is_empty()
            || !controller
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(ShellflipError::new_err(format!(
                "controller name must be letters, digits, '_' or '-', got '{controller}'"
            )));
        }
        let parameters: Value = serde_json::from_str(parameters_json)
            .map_err(|e| ShellflipError::new_err(format!("parameters are not valid JSON: {e}")))?;
        // The binary's output rule, `.partial` name included: never over the
        // model (an input), a device or a directory.
        let path = shellflip::log::check_output(&path, "log", &[std::path::Path::new(mjcf)])
            .map_err(py_err)?;
        let world = World::load(mjcf, &EnvConfig::default()).map_err(py_err)?;
        let mjcf_text = shellflip::files::read_text(
            std::path::Path::new(mjcf),
            "the model",
            shellflip::files::MAX_MJCF_BYTES,
        )
        .map_err(py_err)?;
        let info = RunInfo {
            controller: controller.to_string(),
            seed,
            mjcf_text,
            parameters,
        };
        let writer = EvalLog::create(
            Some(&path),
            None,
            &info,
            &world.model,
            world.robot.edge_angle,
        )
        .map_err(py_err)?;
        Ok(PyLog {
            writer: Some(writer),
            controller: controller.to_string(),
            traces: Vec::new(),
            path,
        })
    }

    /// Appends the episode `env` just finished.
    fn add(&mut self, env: &Bound<'_, PyEnv>) -> PyResult<()> {
        let env = exclusive(env)?;
        let writer = self.writer.as_mut().ok_or_else(|| {
            ShellflipError::new_err(format!("log {} is already finished", self.path.display()))
        })?;
        let trace = match &env.recorder {
            Some(r) if env.ended => r.trace().clone(),
            _ => return Err(ShellflipError::new_err(
                "the environment's episode has not ended: step it until terminated or truncated",
            )),
        };
        writer.trace(&trace).map_err(py_err)?;
        self.traces.push(trace);
        Ok(())
    }

    /// Episodes appended so far.
    fn __len__(&self) -> usize {
        self.traces.len()
    }

    /// Writes the summary, completes the file and gives it its final name.
    fn finish(&mut self) -> PyResult<()> {
        let writer = self.writer.take().ok_or_else(|| {
            ShellflipError::new_err(format!("log {} is already finished", self.path.display()))
        })?;
        let row = table2(&self.controller, &self.traces, None);
        writer.finish(&row).map_err(py_err)
    }

    /// Gives the log up (after an exception): its `.partial` file is removed
    /// and nothing is written under its name.
    fn abandon(&mut self) {
        if let Some(writer) = self.writer.take() {
            writer.abandon();
        }
    }
}

impl Drop for PyLog {
    /// A log dropped unfinished leaves no `.partial` file behind.
    fn drop(&mut self) {
        self.abandon();
    }
}
