//! `shellflip._core`: the Rust recovery environment ([`shellflip::env::Env`])
//! and the MCAP eval log, for the Gymnasium environment in `shellflip/env.py`.
//!
//! Everything the task defines — reset, physics, reward, termination, push,
//! the recovered criterion — runs here in Rust, exactly as in the `shellflip`
//! binary; Python only wraps it. Physics runs with the GIL released, and every
//! Rust error becomes a `shellflip.ShellflipError` with the binary's one-line
//! message.

#![deny(unsafe_code)]

mod log;
use log::PyLog;

use numpy::PyArray1;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use serde_json::Value;
use shellflip::env::{
    proprio_fields, ActionMode, Env, EnvConfig, Observation, Push, Start, Step, JOINTS,
    JOINT_NAMES, OBS_DIM, OBS_FIELDS, PROPRIO_DIM,
};
use shellflip::error::Error;
use shellflip::robot::Robot;
use shellflip::rollout::Recorder;
use shellflip::sim::Model;
use std::sync::Mutex;
use std::time::Instant;

create_exception!(
    _core,
    ShellflipError,
    PyException,
    "An error of the shellflip task (bad model, config, action or log), with the binary's one-line message."
);

/// `e` as a Python exception, its message on one line as the binary prints it.
fn py_err(e: impl Into<Error>) -> PyErr {
    // A refused setting is named as the config's JSON key, without backticks.
    ShellflipError::new_err(e.into().rename_settings(str::to_string).to_string())
}

/// A loaded model and the robot's parts in it: what an [`Env`] borrows.
struct World {
    model: Model,
    robot: Robot,
}

impl World {
    /// The model an environment of `cfg` runs on (the terrain model on the
    /// terrain task), and its robot.
    fn load(mjcf: &str, cfg: &EnvConfig) -> Result<World, Error> {
        let model = shellflip::env::terrain::task_model(std::path::Path::new(mjcf), cfg)?;
        let robot = Robot::new(&model)?;
        Ok(World { model, robot })
    }
}

self_cell::self_cell!(
    /// A [`World`] together with the [`Env`] that borrows it.
    struct Sim {
        owner: World,
        #[covariant]
        dependent: Env,
    }
);

/// The environment config: the defaults with the keys of the JSON object
/// `overrides` replaced (nested objects merge; an unknown key is an error).
fn config_from_json(overrides: &str) -> Result<EnvConfig, Error> {
    let user: Value = serde_json::from_str(overrides)
        .map_err(|e| Error::new(format!("env config is not valid JSON: {e}")))?;
    let mut base = serde_json::to_value(EnvConfig::default())?;
    // The terrain ranges and the action mode, left out of the default's
    // JSON, may be given too.
    base["terrain"] = Value::Null;
    base["action"] = Value::from(ActionMode::Swing.name());
    merge(&mut base, &user, "")?;
    let cfg: EnvConfig =
        serde_json::from_value(base).map_err(|e| Error::new(format!("bad env config: {e}")))?;
    // Validated by `Env::new`, against the model's timestep: the one validation.
    Ok(cfg)
}

/// Writes `user`'s keys into `base`, recursively; `path` names the object for errors.
fn merge(base: &mut Value, user: &Value, path: &str) -> Result<(), Error> {
    let (Value::Object(b), Value::Object(u)) = (&mut *base, user) else {
        *base = user.clone();
        return Ok(());
    };
    for (k, v) in u {
        let name = format!("{path}{k}");
        match b.get_mut(k) {
            Some(slot) if slot.is_object() && v.is_object() => merge(slot, v, &format!("{name}."))?,
            // A settings object (or an absent one: the push, the ranges) is
            // given by its keys, never as an array read field by field.
            Some(slot) if (slot.is_object() || slot.is_null()) && v.is_array() => {
                return Err(Error::new(format!(
                    "env config key '{name}' must be an object of named keys, not an array"
                )))
            }
            Some(slot) => *slot = v.clone(),
            None => return Err(Error::new(format!("unknown env config key '{name}'"))),
        }
    }
    Ok(())
}

/// The observation `obs` of `env` as a float64 array: `OBS_FIELDS`, and in
/// the joints mode then the robot's sensing (`PROPRIO_FIELDS`).
fn obs_array<'py>(py: Python<'py>, env: &Env<'_>, obs: &Observation) -> Bound<'py, PyArray1<f64>> {
    match env.action_mode() {
        ActionMode::Swing => PyArray1::from_slice(py, &obs.to_array()),
        ActionMode::Joints => {
            let mut all = obs.to_array().to_vec();
            all.extend(env.proprio().to_array());
            PyArray1::from_vec(py, all)
        }
    }
}

/// Length of the observation of action mode `mode`.
fn obs_dim_of(mode: ActionMode) -> usize {
    match mode {
        ActionMode::Swing => OBS_DIM,
        ActionMode::Joints => OBS_DIM + PROPRIO_DIM,
    }
}

/// The paper's state by name (and the contact force), into `info`.
fn put_state(info: &Bound<'_, PyDict>, obs: &Observation) -> PyResult<()> {
    info.set_item("x", obs.x)?;
    info.set_item("x_dot", obs.x_dot)?;
    info.set_item("theta", obs.theta)?;
    info.set_item("theta_dot", obs.theta_dot)?;
    info.set_item("phi", obs.phi)?;
    info.set_item("phi_dot", obs.phi_dot)?;
    info.set_item("contact_force", obs.contact_force)?;
    Ok(())
}

/// The action as `n` floats (1 in the 1-D mode, 8 in the joints mode): a
/// Python number (for one), a sequence or an array of `n` numbers.
fn action_values(action: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let exactly = |values: Vec<f64>| {
        if values.len() == n {
            Ok(values)
        } else if n == 1 {
            Err(ShellflipError::new_err(format!(
                "action must hold exactly one number, got {}",
                values.len()
            )))
        } else {
            Err(ShellflipError::new_err(format!(
                "action must hold exactly {n} numbers in the joints mode, got {}",
                values.len()
            )))
        }
    };
    if let Ok(a) = action.extract::<f64>() {
        return exactly(vec![a]);
    }
    if let Ok(values) = action.extract::<Vec<f64>>() {
        return exactly(values);
    }
    let values: Vec<f64> = action
        .call_method0("__array__")
        .and_then(|a| a.call_method0("ravel"))
        .and_then(|a| a.call_method0("tolist"))
        .and_then(|a| a.extract())
        .map_err(|_| {
            ShellflipError::new_err(if n == 1 {
                "action must be a number or an array of one number".to_string()
            } else {
                format!("action must be an array of {n} numbers")
            })
        })?;
    exactly(values)
}

/// One recovery environment: the Rust `Env` on its own model.
#[pyclass(module = "shellflip._core", name = "Env")]
struct PyEnv {
    /// The environment; only ever used through `&mut self` (`Mutex::get_mut`,
    /// no locking): the mutex makes the class `Sync` as PyO3 requires.
    sim: Mutex<Sim>,
    /// The trace of the current (or just finished) episode.
    recorder: Option<Recorder>,
    /// Episodes started so far (the next one's index).
    episodes: usize,
    /// The current episode has ended.
    ended: bool,
}

/// The environment `slf` for one call, or a `ShellflipError` when another
/// Python thread is inside one of its calls (they release the GIL while the
/// physics runs): an env belongs to one thread at a time.
fn exclusive<'py>(slf: &Bound<'py, PyEnv>) -> PyResult<PyRefMut<'py, PyEnv>> {
    slf.try_borrow_mut().map_err(|_| {
        ShellflipError::new_err(
            "this environment is in use by another thread (a call of it is running): give each thread its own environment",
        )
    })
}

impl PyEnv {
    /// The environment (exclusive through `&mut self`).
    fn sim(&mut self) -> &mut Sim {
        self.sim
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Starts the trace of an episode just reset from `seed`.
    fn begin_trace(&mut self, seed: u64) {
        let episode = self.episodes;
        let recorder = Recorder::new(self.sim().borrow_dependent(), episode, seed);
        self.recorder = Some(recorder);
        self.episodes += 1;
        self.ended = false;
    }

    /// The observation and `info` of a reset.
    fn reset_result<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Observation,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let info = PyDict::new(py);
        let env = self.sim().borrow_dependent();
        info.set_item("t", env.data().time())?;
        put_state(&info, obs)?;
        Ok((obs_array(py, env, obs), info))
    }
}

#[pymethods]
impl PyEnv {
    /// Loads `mjcf` and builds the environment with `config_json` (a JSON
    /// object of overrides of the default env config).
    #[new]
    fn new(py: Python<'_>, mjcf: &str, config_json: &str) -> PyResult<PyEnv> {
        let cfg = config_from_json(config_json).map_err(py_err)?;
        let world = py.detach(|| World::load(mjcf, &cfg)).map_err(py_err)?;
        let sim = Sim::try_new(world, |w| Env::new(&w.model, &w.robot, cfg)).map_err(py_err)?;
        Ok(PyEnv {
            sim: Mutex::new(sim),
            recorder: None,
            episodes: 0,
            ended: false,
        })
    }

    /// Starts an episode from `seed` (the Rust `Env::reset`).
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let sim = this
            .sim
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let obs = py
            .detach(|| sim.with_dependent_mut(|_, env| env.reset(Start::Seed(seed))))
            .map_err(py_err)?;
        this.begin_trace(seed);
        this.reset_result(py, &obs)
    }

    /// Starts an episode from `inverted` rolled by `roll` (rad) at `roll_rate`
    /// (rad/s), hips at `legs` (rad); `seed` is only recorded in the trace.
    fn reset_to<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        roll: f64,
        roll_rate: f64,
        legs: [f64; 4],
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let sim = this
            .sim
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let obs = py
            .detach(|| {
                sim.with_dependent_mut(|_, env| {
                    env.reset(Start::Pose {
                        roll,
                        roll_rate,
                        legs,
                    })
                })
            })
            .map_err(py_err)?;
        this.begin_trace(seed);
        this.reset_result(py, &obs)
    }

    /// Sets the push of the next episodes (`None`: no push).
    #[pyo3(signature = (force_n=None, start_s=1.0, duration_s=0.2))]
    fn set_push(
        slf: &Bound<'_, Self>,
        force_n: Option<f64>,
        start_s: f64,
        duration_s: f64,
    ) -> PyResult<()> {
        let push = match force_n {
            Some(force_n) => {
                let p = Push {
                    force_n,
                    start_s,
                    duration_s,
                };
                Some(p)
            }
            None => None,
        };
        exclusive(slf)?
            .sim()
            .with_dependent_mut(|_, env| env.set_push(push))
            .map_err(py_err)
    }

    /// One control step (the Rust `Env::step`): returns
    /// `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let mut this = exclusive(slf)?;
        let this = &mut *this;
        let sim = this
            .sim
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let mode = sim.borrow_dependent().action_mode();
        let a = action_values(action, mode.dim())?;
        let recorder = &mut this.recorder;
        let ended = &mut this.ended;
        let step: Step = py
            .detach(|| {
                sim.with_dependent_mut(|_, env| {
                    let before = env.observation();
                    let step = match mode {
                        ActionMode::Swing => env.step(a[0])?,
                        ActionMode::Joints => env.step_joints(&a)?,
                    };
                    if let Some(rec) = recorder.as_mut() {
                        *ended = match mode {
                            ActionMode::Swing => rec.record(env, before, a[0], &step),
                            ActionMode::Joints => {
                                let mut joints = [0.0; JOINTS];
                                joints.copy_from_slice(&a);
                                rec.record_joints(env, before, &joints, &step)
                            }
                        };
                    }
                    Ok::<Step, shellflip::env::EnvError>(step)
                })
            })
            .map_err(py_err)?;
        let info = PyDict::new(py);
        let i = &step.info;
        info.set_item("t", i.t)?;
        info.set_item("recovered", step.terminated)?;
        info.set_item("recovered_since", i.recovered_since)?;
        info.set_item("unstable", i.unstable)?;
        info.set_item("pushing", i.pushing)?;
        info.set_item("feet_down", i.feet_down)?;
        put_state(&info, &step.obs)?;
        Ok((
            obs_array(py, sim.borrow_dependent(), &step.obs),
            step.reward,
            step.terminated,
            step.truncated,
            info,
        ))
    }

    /// Control period (s).
    #[getter]
    fn dt(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(exclusive(slf)?.sim().borrow_dependent().dt())
    }

    /// Length of the observation (7; 41 in the joints mode).
    #[getter]
    fn obs_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        let mode = exclusive(slf)?.sim().borrow_dependent().action_mode();
        Ok(obs_dim_of(mode))
    }

    /// Length of the action (1; 8 in the joints mode).
    #[getter]
    fn action_dim(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(exclusive(slf)?.sim().borrow_dependent().action_mode().dim())
    }

    /// The env config in force (push included), as JSON.
    #[getter]
    fn config_json(slf: &Bound<'_, Self>) -> PyResult<String> {
        serde_json::to_string(exclusive(slf)?.sim().borrow_dependent().config()).map_err(py_err)
    }

    /// The current episode has ended (terminated or truncated).
    #[getter]
    fn episode_over(&self) -> bool {
        self.ended
    }
}

/// The reset seed of episode `i` of a batch seeded with `seed`, as `shellflip eval` uses it.
#[pyfunction]
fn episode_seed(seed: u64, i: usize) -> u64 {
    shellflip::eval::episode_seed(seed, i)
}

/// Episode length of the step-rate benchmark (s): long enough never to end.
const BENCH_TIME_LIMIT_S: f64 = 1e9;

/// `Env::step` calls per second in Rust alone on `mjcf` with the default
/// config (a time limit of 1e9 s), over `steps` steps of the same square-wave actions
/// as `shellflip bench`: the reference for the Python binding's rate.
#[pyfunction]
fn rust_step_rate(py: Python<'_>, mjcf: &str, steps: usize) -> PyResult<f64> {
    py.detach(|| {
        let world = World::load(mjcf, &EnvConfig::default())?;
        let cfg = EnvConfig {
            time_limit_s: BENCH_TIME_LIMIT_S,
            ..EnvConfig::default()
        };
        let mut env = Env::new(&world.model, &world.robot, cfg)?;
        env.reset(Start::Seed(0))?;
        let start = Instant::now();
        for i in 0..steps {
            let a = if (i / 50) % 2 == 0 { 0.3 } else { -0.3 };
            env.step(a)?;
        }
        Ok::<f64, Error>(steps as f64 / start.elapsed().as_secs_f64())
    })
    .map_err(py_err)
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ShellflipError", m.py().get_type::<ShellflipError>())?;
    m.add_class::<PyEnv>()?;
    m.add_class::<PyLog>()?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(rust_step_rate, m)?)?;
    m.add("OBS_DIM", OBS_DIM)?;
    // Definitions the Python side shares with the Rust side, from their one
    // source here (the scripts and the env import them from `shellflip`).
    m.add("OBS_FIELDS", PyTuple::new(m.py(), OBS_FIELDS)?)?;
    m.add("PROPRIO_FIELDS", PyTuple::new(m.py(), proprio_fields())?)?;
    m.add("JOINT_NAMES", PyTuple::new(m.py(), JOINT_NAMES)?)?;
    m.add(
        "ACTION_MODES",
        PyTuple::new(m.py(), ActionMode::ALL.map(ActionMode::name))?,
    )?;
    m.add(
        "ACTOR_FEATURES",
        PyTuple::new(m.py(), shellflip::ddpg::FEATURES)?,
    )?;
    m.add("ROLL_HYSTERESIS", shellflip::metrics::ROLL_HYSTERESIS)?;
    let paper = PyDict::new(m.py());
    for (controller, adjustment, periods, push_adjustment, tolerance_rel) in
        shellflip::metrics::paper_table2()
    {
        paper.set_item(
            controller,
            (adjustment, periods, push_adjustment, tolerance_rel),
        )?;
    }
    m.add("PAPER_TABLE2", paper)?;
    let push = Push::standard();
    let standard = PyDict::new(m.py());
    standard.set_item("force_n", push.force_n)?;
    standard.set_item("start_s", push.start_s)?;
    standard.set_item("duration_s", push.duration_s)?;
    m.add("STANDARD_PUSH", standard)?;
    Ok(())
}
