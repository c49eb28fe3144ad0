//! [`Ground`]: one episode's terrain, drawn from its seed, and written into its model copy.

use super::field::*;
use super::model::{switch, IDENTITY};
use super::ranges::*;
use crate::rng::Rng;
use crate::sim::{Model, ObjType, Solid};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, SQRT_2};

/// The kinds of generated terrain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Rough,
    Stones,
    Stairs,
    Slope,
}

impl Kind {
    /// Every kind, in the order of [`KindWeights`]'s fields.
    pub const ALL: [Kind; 4] = [Kind::Rough, Kind::Stones, Kind::Stairs, Kind::Slope];

    /// The kind's name as JSON and the logs write it.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Rough => "rough",
            Kind::Stones => "stones",
            Kind::Stairs => "stairs",
            Kind::Slope => "slope",
        }
    }
}

/// Where the robot lies on stairs ([`StairWeights`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    Flight,
    Edge,
    Foot,
}

/// One plane wave of rough ground: `amplitude · cos(k·(x cos θ + y sin θ) + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wave {
    pub amplitude_m: f64,
    /// Wavenumber k = 2π / wavelength (rad/m).
    pub wavenumber: f64,
    /// Direction θ (rad).
    pub direction: f64,
    pub phase: f64,
}

/// One stone: a dome (half an ellipsoid of revolution) or a square block.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stone {
    pub centre_m: [f64; 2],
    /// Radius of a dome, half the side of a block (m).
    pub radius_m: f64,
    pub height_m: f64,
    pub block: bool,
    /// A block's turn about world z (rad).
    pub yaw: f64,
}

/// A flight of stairs: `steps` risers of `rise_m`, one every `tread_m` along
/// the uphill direction, the first at distance `first_riser_m` from the origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stairs {
    pub placement: Placement,
    pub rise_m: f64,
    pub tread_m: f64,
    pub steps: usize,
    /// Uphill direction from world x towards +y (rad).
    pub azimuth: f64,
    /// Signed distance of the first riser from the origin, uphill (m).
    pub first_riser_m: f64,
}

/// One episode's generated ground, drawn from a [`Terrain`] ([`Ground::draw`]):
/// its height at every point ([`Ground::height`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Ground {
    /// Sum of plane waves at several scales, less its value at the origin.
    Rough {
        waves: Vec<Wave>,
        /// The sum's value at the origin, subtracted everywhere (m).
        origin_m: f64,
    },
    /// Flat ground at 0 with stones on it (where stones overlap, the higher counts).
    Stones {
        stones: Vec<Stone>,
    },
    Stairs(Stairs),
    Slope {
        /// Inclination (rad).
        slope: f64,
        /// Uphill direction from world x towards +y (rad).
        azimuth: f64,
    },
}

/// Index of the random stream a terrain's draw comes from ([`Rng::derive`] of
/// the episode seed): independent of the randomized task's streams.
pub const TERRAIN_STREAM: u64 = 0x7e77_a1e0;

/// Waves per scale of rough ground.
const WAVES_PER_SCALE: usize = 3;

/// Picks an index by non-negative weights (not all zero), with one draw.
fn pick(rng: &mut Rng, w: &[f64]) -> usize {
    let total: f64 = w.iter().sum();
    let mut u = rng.uniform() * total;
    for (i, &x) in w.iter().enumerate() {
        if u < x {
            return i;
        }
        u -= x;
    }
    // Rounding left u at the top: the last positive weight.
    w.iter().rposition(|&x| x > 0.0).unwrap_or(0)
}

/// A uniform integer in `lo..=hi`.
fn count(rng: &mut Rng, [lo, hi]: [usize; 2]) -> usize {
    lo + rng.below(hi - lo + 1)
}

impl Ground {
    /// The ground of episode seed `seed`: the same seed gives the same ground.
    /// `t` must pass [`Terrain::validate`].
    pub fn draw(t: &Terrain, seed: u64) -> Ground {
        let mut rng = Rng::derive(seed, TERRAIN_STREAM);
        let k = &t.kinds;
        let kind = Kind::ALL[pick(&mut rng, &[k.rough, k.stones, k.stairs, k.slope])];
        let mut u = |[lo, hi]: [f64; 2]| rng.range(lo, hi);
        match kind {
            Kind::Rough => {
                let amplitude = u(t.rough_amplitude_m);
                let wavelength = u(t.rough_wavelength_m);
                let mut waves = Vec::with_capacity(t.rough_scales * WAVES_PER_SCALE);
                for s in 0..t.rough_scales {
                    let scale = 0.5f64.powi(s as i32);
                    for _ in 0..WAVES_PER_SCALE {
                        waves.push(Wave {
                            amplitude_m: scale,
                            wavenumber: 2.0 * PI / (wavelength * scale),
                            direction: u([0.0, PI]),
                            phase: u([0.0, 2.0 * PI]),
                        });
                    }
                }
                let mut g = Ground::Rough {
                    waves,
                    origin_m: 0.0,
                };
                // Shift to 0 at the origin, then scale the largest |height|
                // on the terrain's vertices to the drawn amplitude.
                let origin = g.height(0.0, 0.0);
                let peak = grid_points()
                    .map(|(x, y)| (g.height(x, y) - origin).abs())
                    .fold(0.0, f64::max);
                let gain = if peak > 0.0 { amplitude / peak } else { 0.0 };
                if let Ground::Rough { waves, origin_m } = &mut g {
                    for w in waves.iter_mut() {
                        w.amplitude_m *= gain;
                    }
                    *origin_m = origin * gain;
                }
                g
            }
            Kind::Stones => {
                let n = count(&mut rng, t.stone_count);
                let mut u = |[lo, hi]: [f64; 2]| rng.range(lo, hi);
                let stones = (0..n)
                    .map(|_| {
                        let r = t.stone_spread_m * u([0.0, 1.0]).sqrt();
                        let a = u([0.0, 2.0 * PI]);
                        Stone {
                            centre_m: [r * a.cos(), r * a.sin()],
                            radius_m: u(t.stone_radius_m),
                            height_m: u(t.stone_height_m),
                            block: u([0.0, 1.0]) < t.stone_block_probability,
                            yaw: u([0.0, PI / 2.0]),
                        }
                    })
                    .collect();
                Ground::Stones { stones }
            }
            Kind::Stairs => {
                let p = &t.stair_placement;
                let placement = [Placement::Flight, Placement::Edge, Placement::Foot]
                    [pick(&mut rng, &[p.flight, p.edge, p.foot])];
                let steps = count(&mut rng, t.stair_steps);
                let mut u = |[lo, hi]: [f64; 2]| rng.range(lo, hi);
                let rise_m = u(t.stair_rise_m);
                let tread_m = u(t.stair_tread_m);
                let azimuth = u(t.stair_azimuth_deg).to_radians();
                // The riser in the middle of the flight (0-based).
                let middle = (steps / 2) as f64;
                let first_riser_m = match placement {
                    // The origin above the tread just below the middle riser
                    // (a flight of one step: its top).
                    Placement::Flight => -(middle.max(1.0) - 1.0 + u([0.0, 1.0])) * tread_m,
                    Placement::Edge => u(t.stair_edge_offset_m) - middle * tread_m,
                    Placement::Foot => u(t.stair_foot_distance_m),
                };
                Ground::Stairs(Stairs {
                    placement,
                    rise_m,
                    tread_m,
                    steps,
                    azimuth,
                    first_riser_m,
                })
            }
            Kind::Slope => Ground::Slope {
                slope: u(t.slope_deg).to_radians(),
                azimuth: u(t.slope_azimuth_deg).to_radians(),
            },
        }
    }

    /// The ground's kind.
    pub fn kind(&self) -> Kind {
        match self {
            Ground::Rough { .. } => Kind::Rough,
            Ground::Stones { .. } => Kind::Stones,
            Ground::Stairs(_) => Kind::Stairs,
            Ground::Slope { .. } => Kind::Slope,
        }
    }

    /// Height of the ground at world (x, y) (m), as the generator defines it
    /// (the height field samples it at its vertices).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match self {
            Ground::Rough { waves, origin_m } => {
                waves
                    .iter()
                    .map(|w| {
                        let s = x * w.direction.cos() + y * w.direction.sin();
                        w.amplitude_m * (w.wavenumber * s + w.phase).cos()
                    })
                    .sum::<f64>()
                    - origin_m
            }
            Ground::Stones { stones } => stones
                .iter()
                .map(|s| {
                    let (dx, dy) = (x - s.centre_m[0], y - s.centre_m[1]);
                    if s.block {
                        let (sn, cs) = s.yaw.sin_cos();
                        let (u, v) = (cs * dx + sn * dy, -sn * dx + cs * dy);
                        if u.abs() <= s.radius_m && v.abs() <= s.radius_m {
                            s.height_m
                        } else {
                            0.0
                        }
                    } else {
                        let q = 1.0 - (dx * dx + dy * dy) / (s.radius_m * s.radius_m);
                        s.height_m * q.max(0.0).sqrt()
                    }
                })
                .fold(0.0, f64::max),
            Ground::Stairs(s) => s.height(x, y),
            Ground::Slope { slope, azimuth } => {
                slope.tan() * (x * azimuth.cos() + y * azimuth.sin())
            }
        }
    }

    /// Writes this ground into `model`, a fresh copy of a
    /// [`model`](super::model()) built for [`Source::Generated`](super::Source::Generated) (which starts
    /// flat, on its plane): rough ground into the height field, which
    /// replaces the plane; stones as boxes and ellipsoids on the plane;
    /// stairs as one box a step, on the plane lowered to the flight's foot;
    /// a slope as the plane tilted. Every part is exact where MuJoCo collides
    /// it with the robot, except rough ground, which the height field samples
    /// at its vertices.
    pub fn write(&self, model: &mut Model) {
        let id = |m: &Model, name: &str| {
            m.id(ObjType::Geom, name)
                .expect("a generated terrain model has its parts")
        };
        let plane = id(model, PLANE);
        let on = (model.geom_contype()[plane], model.geom_conaffinity()[plane]);
        let solids: Vec<usize> = (0..SOLIDS).map(|i| id(model, &solid_name(i))).collect();
        let mut used = 0;
        let mut solid = |m: &mut Model, shape: Solid, size: [f64; 3], pos: [f64; 3], yaw: f64| {
            let g = solids[used];
            used += 1;
            m.set_geom_shape(g, shape, size);
            m.set_geom_pose(g, pos, yaw_quat(yaw));
            switch(m, g, on);
        };
        match self {
            Ground::Rough { .. } => {
                let field = id(model, NAME);
                let hf = model
                    .geom_hfield(field)
                    .expect("a generated terrain model has its height field");
                for (v, (x, y)) in model.hfield_data_mut(hf).iter_mut().zip(grid_points()) {
                    *v = stored(self.height(x, y));
                }
                switch(model, field, on);
                switch(model, plane, (0, 0));
            }
            Ground::Stones { stones } => {
                for s in stones.iter().filter(|s| s.height_m > 0.0) {
                    let [x, y] = s.centre_m;
                    let (r, h) = (s.radius_m, s.height_m);
                    if s.block {
                        solid(model, Solid::Box, [r, r, h / 2.0], [x, y, h / 2.0], s.yaw);
                    } else {
                        solid(model, Solid::Ellipsoid, [r, r, h], [x, y, 0.0], 0.0);
                    }
                }
            }
            Ground::Stairs(st) => {
                let floor = -st.risers_below(0.0);
                model.set_geom_pose(plane, [0.0, 0.0, floor], IDENTITY);
                let (c, s) = (st.azimuth.cos(), st.azimuth.sin());
                // The last step reaches past the terrain's far corner.
                let far = SQRT_2 * HALF_SIDE_M + st.tread_m;
                for i in 0..st.steps {
                    let from = st.first_riser_m + i as f64 * st.tread_m;
                    let to = if i + 1 == st.steps {
                        far.max(from + st.tread_m)
                    } else {
                        from + st.tread_m
                    };
                    let half_z = (i + 1) as f64 * st.rise_m / 2.0;
                    if half_z <= 0.0 {
                        continue;
                    }
                    let mid = (from + to) / 2.0;
                    solid(
                        model,
                        Solid::Box,
                        [(to - from) / 2.0, far, half_z],
                        [mid * c, mid * s, floor + half_z],
                        st.azimuth,
                    );
                }
            }
            Ground::Slope { slope, azimuth } => {
                // The normal tilted away from the uphill direction: rotation
                // by `slope` about (sin az, −cos az, 0).
                let (h, k) = ((slope / 2.0).sin(), (slope / 2.0).cos());
                let q = [k, h * azimuth.sin(), -h * azimuth.cos(), 0.0];
                model.set_geom_pose(plane, [0.0; 3], q);
            }
        }
    }
}

/// The rotation by `yaw` about world z (w, x, y, z).
fn yaw_quat(yaw: f64) -> [f64; 4] {
    [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]
}

impl Stairs {
    /// Height at world (x, y): the risers up to there, less those up to the
    /// origin (so the origin's ground is at 0).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let s = x * self.azimuth.cos() + y * self.azimuth.sin();
        self.risers_below(s) - self.risers_below(0.0)
    }

    /// Total rise of the risers at or below distance `s` uphill (m).
    pub fn risers_below(&self, s: f64) -> f64 {
        let n = ((s - self.first_riser_m) / self.tread_m).floor() + 1.0;
        n.clamp(0.0, self.steps as f64) * self.rise_m
    }
}
