//! LQR on the linearized rocking: MuJoCo's own linearization, a Riccati solve,
//! and a resonant reference whose amplitude grows until the flip.
//!
//! Design (`docs/controllers.md`): `mjd_transitionFD` linearizes one physics
//! step at the inverted rest; ten of them make one 50 Hz control step. The
//! 28-dimensional tangent state is projected onto `[φ, θ, φ̇, θ̇]` (roll,
//! mean hip angle, their rates; a roll carries the rolling-without-slip
//! translation −R·φ along y). The hip servo settles within a control step, so
//! the legs are residualized (their quasi-steady state substituted), leaving
//! the rocking `x = [φ, φ̇]` driven by the normalized action. (Keeping θ, θ̇ as
//! states makes the gain chatter: the linear model does not know the servo's
//! torque cap.) The discrete algebraic Riccati equation gives `K`; the
//! controller applies `a = −K (x̂ − x_ref)` where `x_ref` is the current roll
//! angle with the roll rate of a rocking `margin` larger in amplitude, so
//! regulating to it pumps energy in at the resonance, swing after swing (a
//! reference that also scales φ makes the gain push statically and the robot
//! can stall on a tilted equilibrium after a push). The measured roll rate
//! carries the legs' reaction (it chatters at ≈ 3 Hz), so `x̂` comes from a
//! steady-state Kalman filter on the same model that measures φ only — its
//! gain from the same Riccati solver on the dual system (LQG), guarded: an
//! action of one sign for a whole rocking period hands the episode over to
//! the differenced measured roll (`Lqr::act`). Then the shared
//! kick/fold/push-up tail.

use super::finisher::{Finisher, FinisherGains};
use super::tuning::Tuning;
use super::Controller;
use crate::env::Observation;
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sim::{transition_fd, Data, Model};
use nalgebra::{DMatrix, Matrix2, RowVector2, Vector2};

/// Solves the discrete algebraic Riccati equation
/// `P = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA` by iterating the Riccati
/// difference equation from `P = Q` until it stops changing.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let mut p = q.clone();
    for _ in 0..200_000 {
        // P⁺ = Q + AᵀPA − AᵀPB·K(P), with K(P) the gain for the current P.
        let k = gain(a, b, r, &p)?;
        let next = q + a.transpose() * &p * a - a.transpose() * &p * b * k;
        let change = (&next - &p).amax();
        p = next;
        if !p.iter().all(|x| x.is_finite()) {
            break;
        }
        if change <= 1e-12 * p.amax().max(1.0) {
            return Ok(p);
        }
    }
    Err(Error::new(
        "Riccati iteration did not converge (is (A, B) stabilizable?)",
    ))
}

/// The LQR gain `K = (R + BᵀPB)⁻¹ BᵀPA` for the DARE solution `P`.
pub fn gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let btp = b.transpose() * p;
    let s = r + &btp * b;
    let s_inv = s
        .try_inverse()
        .ok_or_else(|| Error::new("R + BᵀPB is singular"))?;
    Ok(s_inv * btp * a)
}

/// The reduced rocking model: `x⁺ = A x + B a` per control step, `x = [φ, φ̇]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RockingModel {
    pub a: Matrix2<f64>,
    pub b: Vector2<f64>,
}

/// Linearizes the robot at the inverted rest over one control step of `substeps` physics steps.
pub fn linearize_rocking(model: &Model, robot: &Robot, substeps: usize) -> Result<RockingModel> {
    let mut data = Data::new(model)?;
    data.reset_keyframe(robot.key_inverted)?;
    // Let the contact settle into its rest penetration first.
    for _ in 0..500 {
        data.step()?;
    }
    data.qvel_mut().fill(0.0);
    data.forward()?;
    let lin = transition_fd(&mut data, 1e-6, true)?;
    let nv = model.nv();
    let mut a_step = DMatrix::identity(2 * nv, 2 * nv);
    let mut b_step = DMatrix::zeros(2 * nv, 1);
    let mut b_hips = DMatrix::zeros(2 * nv, 1);
    for &act in &robot.hip_act {
        for i in 0..2 * nv {
            b_hips[(i, 0)] += lin.b[(i, act)] * robot.hip_target_max;
        }
    }
    for _ in 0..substeps {
        b_step = &lin.a * &b_step + &b_hips;
        a_step = &lin.a * &a_step;
    }
    // Lift: reduced → tangent state; project: tangent → reduced.
    let roll = robot.root_dof + 3;
    let slide = robot.root_dof + 1;
    let mut lift = DMatrix::zeros(2 * nv, 4);
    let mut project = DMatrix::zeros(4, 2 * nv);
    for (k, off) in [(0usize, 0usize), (2, nv)] {
        lift[(off + roll, k)] = 1.0;
        lift[(off + slide, k)] = -robot.arc_radius;
        project[(k, off + roll)] = 1.0;
        for &h in &robot.hip_dof {
            lift[(off + h, k + 1)] = 1.0;
            project[(k + 1, off + h)] = 0.25;
        }
    }
    let a = &project * a_step * &lift;
    let b = &project * b_step;
    // Residualize the legs (rows/cols 1, 3): h = (I − A_hh)⁻¹ (A_hp p + B_h u).
    let (p, h) = ([0usize, 2], [1usize, 3]);
    let part = |rows: [usize; 2], cols: [usize; 2]| Matrix2::from_fn(|i, j| a[(rows[i], cols[j])]);
    let (a_pp, a_ph, a_hp, a_hh) = (part(p, p), part(p, h), part(h, p), part(h, h));
    let (b_p, b_h) = (
        Vector2::new(b[(0, 0)], b[(2, 0)]),
        Vector2::new(b[(1, 0)], b[(3, 0)]),
    );
    let m = (Matrix2::identity() - a_hh)
        .try_inverse()
        .ok_or_else(|| Error::new("the legs' linearization has no steady state"))?;
    Ok(RockingModel {
        a: a_pp + a_ph * m * a_hp,
        b: b_p + a_ph * m * b_h,
    })
}

/// Weights and reference of the LQR controller.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LqrGains {
    /// Diagonal of Q for [φ, φ̇].
    pub q: [f64; 2],
    /// R (scalar input weight).
    pub r: f64,
    /// How far above the current rocking amplitude the reference rate is (rad).
    pub margin: f64,
    /// Rocking frequency for the phase-plane amplitude (rad/s).
    pub omega: f64,
    /// Largest action magnitude.
    pub max_effort: f64,
    /// Kalman filter: process noise variances of [φ, φ̇] per step, measurement noise of φ.
    pub process_noise: [f64; 2],
    pub measurement_noise: f64,
    #[serde(skip)]
    pub finisher: FinisherGains,
}

impl LqrGains {
    /// The gains for the robot measured as `t` (robot.xml's, scaled: [`Tuning`]):
    /// the reference 0.3 rad above the amplitude, ω from the measured period.
    pub fn tuned(t: &Tuning) -> LqrGains {
        LqrGains {
            q: [1.0, 10.0],
            r: 1.0,
            margin: t.angle(0.3),
            omega: t.omega(),
            max_effort: 0.5,
            process_noise: [1e-6, 1e-4],
            measurement_noise: 1e-6,
            finisher: FinisherGains::tuned(t),
        }
    }
}

/// The LQR controller with its precomputed gains and its state estimate.
#[derive(Debug, Clone)]
pub struct Lqr {
    gains: LqrGains,
    model: RockingModel,
    k: RowVector2<f64>,
    /// Kalman gain for the φ measurement.
    l: Vector2<f64>,
    /// Prediction of [φ, φ̇] for this step, and whether it is initialised.
    x_pred: Option<Vector2<f64>>,
    /// How long (s) the pumping law's action has kept one sign, and which
    /// (+1, −1; 0 for a zero action).
    one_sign_for: f64,
    one_sign: f64,
    /// The filter was found stuck this episode: the episode pumps on the
    /// differenced measured roll from then on (`Lqr::act`).
    filter_stuck: bool,
    /// The roll measured at the previous control step (rad), and its rate of
    /// change low-passed with a time constant of a twentieth of the rocking
    /// period (rad/s).
    last_phi: f64,
    roll_rate: f64,
    finisher: Finisher,
}

impl Lqr {
    /// Solves for the gain on `rocking`.
    pub fn new(gains: LqrGains, rocking: &RockingModel) -> Result<Lqr> {
        let a = DMatrix::from_fn(2, 2, |i, j| rocking.a[(i, j)]);
        let b = DMatrix::from_fn(2, 1, |i, _| rocking.b[i]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&gains.q));
        let r = DMatrix::from_element(1, 1, gains.r);
        let p = dare(&a, &b, &q, &r)?;
        let k = gain(&a, &b, &r, &p)?;
        // Kalman filter: the dual Riccati equation, P = A P Aᵀ − … with C = [1 0].
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let w = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&gains.process_noise));
        let v = DMatrix::from_element(1, 1, gains.measurement_noise);
        let sigma = dare(&a.transpose(), &c.transpose(), &w, &v)?;
        let s_inv = (&c * &sigma * c.transpose() + &v)
            .try_inverse()
            .ok_or_else(|| Error::new("Kalman filter: singular innovation covariance"))?;
        let l = &sigma * c.transpose() * s_inv;
        Ok(Lqr {
            gains,
            model: *rocking,
            k: RowVector2::from_fn(|_, j| k[(0, j)]),
            l: Vector2::new(l[(0, 0)], l[(1, 0)]),
            x_pred: None,
            one_sign_for: 0.0,
            one_sign: 0.0,
            filter_stuck: false,
            last_phi: 0.0,
            roll_rate: 0.0,
            finisher: Finisher::new(gains.finisher),
        })
    }

    /// The feedback gain K.
    pub fn k(&self) -> RowVector2<f64> {
        self.k
    }
}

impl Controller for Lqr {
    fn name(&self) -> &'static str {
        "lqr"
    }

    fn reset(&mut self) {
        self.finisher.reset();
        self.x_pred = None;
        self.one_sign_for = 0.0;
        self.one_sign = 0.0;
        self.filter_stuck = false;
        self.last_phi = 0.0;
        self.roll_rate = 0.0;
    }

    /// The pumping law on the filtered state, with a guard against a stuck
    /// filter: pumping at the resonance switches the action's sign every
    /// half rocking period, so an action of one sign for a whole period
    /// means the rate estimate no longer follows the rocking (the linear
    /// model cannot explain a tilted rest that saturated servos hold, and the
    /// filter settles on a biased rate that keeps them saturated). From then
    /// on the episode pumps on [φ, Δφ/dt], the measured roll and its change
    /// over the control step (the gyro's rate carries the legs' reaction and
    /// would make the action chatter).
    fn act(&mut self, obs: &Observation, dt: f64) -> f64 {
        let measured = Vector2::new(obs.phi, obs.phi_dot);
        let g = self.gains;
        if self.x_pred.is_none() {
            self.last_phi = obs.phi;
        }
        let smoothing = dt / (dt + std::f64::consts::TAU / g.omega / 20.0);
        self.roll_rate += smoothing * ((obs.phi - self.last_phi) / dt - self.roll_rate);
        self.last_phi = obs.phi;
        let differenced = Vector2::new(obs.phi, self.roll_rate);
        // Filter: correct the prediction with the measured φ.
        let x = match self.x_pred {
            Some(_) if self.filter_stuck => differenced,
            Some(pred) => pred + self.l * (obs.phi - pred[0]),
            None => measured,
        };
        let a = match self.finisher.act(obs, dt) {
            Some(a) => {
                self.one_sign_for = 0.0;
                a
            }
            None => {
                let amplitude = x[0].hypot(x[1] / g.omega).max(1e-3);
                let x_ref = Vector2::new(x[0], x[1] * ((amplitude + g.margin) / amplitude));
                let a = (-(self.k * (x - x_ref))[0]).clamp(-g.max_effort, g.max_effort);
                let sign = if a != 0.0 { a.signum() } else { 0.0 };
                if sign != 0.0 && sign == self.one_sign {
                    self.one_sign_for += dt;
                } else {
                    self.one_sign_for = 0.0;
                }
                self.one_sign = sign;
                if self.one_sign_for >= std::f64::consts::TAU / g.omega {
                    self.filter_stuck = true;
                }
                a
            }
        };
        self.x_pred = Some(self.model.a * x + self.model.b * a);
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_dare_matches_its_closed_form() {
        // p = a²p − a²b²p²/(r + b²p) + q  ⇒  b²p² + (r − a²r − q b²)p − q r = 0.
        let (a, b, q, r): (f64, f64, f64, f64) = (1.2, 0.5, 2.0, 0.7);
        let c1 = r - a * a * r - q * b * b;
        let closed = (-c1 + (c1 * c1 + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let m = |x: f64| DMatrix::from_element(1, 1, x);
        let p = dare(&m(a), &m(b), &m(q), &m(r)).unwrap();
        assert!(
            (p[(0, 0)] - closed).abs() < 1e-9,
            "{} vs {closed}",
            p[(0, 0)]
        );
    }

    #[test]
    fn dare_of_a_double_integrator_satisfies_the_equation_and_stabilizes() {
        let dt = 0.1;
        let a = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.0, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.5 * dt * dt, dt]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 0.1);
        let p = dare(&a, &b, &q, &r).unwrap();
        let k = gain(&a, &b, &r, &p).unwrap();
        let residual = &q + a.transpose() * &p * &a - a.transpose() * &p * &b * &k - &p;
        assert!(residual.norm() < 1e-8, "{residual}");
        let closed = &a - &b * &k;
        let rho = closed
            .complex_eigenvalues()
            .iter()
            .map(|e| e.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0, "spectral radius {rho}");
    }

    /// Held at a tilted rest the filter's rate estimate can settle on a bias
    /// that keeps the action at one sign; after a whole rocking period of
    /// that, the controller pumps on the rate of the measured roll instead:
    /// a still roll then asks for no action, and a roll moving either way
    /// gets actions of opposite signs.
    #[test]
    fn an_action_held_at_one_sign_for_a_period_hands_over_to_the_measured_roll() {
        let model =
            Model::from_xml_file(concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml")).unwrap();
        let robot = Robot::new(&model).unwrap();
        let rocking = linearize_rocking(&model, &robot, 10).unwrap();
        let gains = LqrGains::tuned(&crate::control::tuning::REFERENCE);
        let mut lqr = Lqr::new(gains, &rocking).unwrap();
        let dt = 0.02;
        let obs = |phi: f64| Observation {
            phi,
            ..Observation::default()
        };
        let steps = (std::f64::consts::TAU / gains.omega / dt).ceil() as usize;
        let held: Vec<f64> = (0..2 * steps).map(|_| lqr.act(&obs(0.2), dt)).collect();
        // The filter drifts into saturation on a still roll, and stays there.
        let stuck = &held[steps / 2..steps];
        assert!(
            stuck
                .iter()
                .all(|a| a.abs() == gains.max_effort && *a == stuck[0]),
            "{held:?}"
        );
        assert_eq!(*held.last().unwrap(), 0.0, "{held:?}");
        let rising = lqr.act(&obs(0.21), dt);
        let _ = lqr.act(&obs(0.21), dt);
        let falling = lqr.act(&obs(0.20), dt);
        assert!(rising * falling < 0.0, "{rising} {falling}");
    }

    #[test]
    fn unstabilizable_systems_are_refused() {
        // An unstable mode the input cannot reach.
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(dare(&a, &b, &q, &r).is_err());
    }
}
