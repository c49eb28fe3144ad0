//! Terrain: the ground the robot falls on, as a MuJoCo height field — rough
//! ground, stones, stairs, real slopes, or a user's own height map — every
//! range in one struct, [`Terrain`], every draw from the episode's seed
//! ([`Ground::draw`]). Definitions: `docs/task.md`, "The terrain task".
//!
//! MuJoCo 2.2.2 cannot add a geom to a compiled model, so the terrain model
//! is compiled from the robot's own MJCF with a height field asset and geom
//! put into its text ([`model`]); the robot's `floor` plane stays in the model
//! but collides with nothing and is not drawn. Each episode writes its heights
//! into its own model copy ([`Ground::write`], through
//! [`crate::sim::Data::use_changed_model`]): the shared terrain model, other
//! episodes and other threads never see them.

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::sim::{Model, ObjType};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, SQRT_2};
use std::path::{Path, PathBuf};

/// Name of the geom (and its body) that places the terrain's height field,
/// and of a generated terrain's height field asset.
pub const NAME: &str = "terrain";
/// Name of the height field asset of a user's map ([`Source::Map`]): one
/// the episodes never write into.
pub const MAP_NAME: &str = "terrain_map";
/// Half the side of the square a generated terrain covers, centred on the
/// world origin where the robot falls (m). Rocking and flipping carry the
/// robot up to about 2 m sideways; beyond the edge there is no ground.
pub const HALF_SIDE_M: f64 = 4.0;
/// Vertices along each side of a generated terrain: 10 cm cells. Finer cells
/// break the shell's contacts: MuJoCo 2.2.2 keeps at most 50 contacts per
/// pair of geoms (`mjMAXCONPAIR`) and makes one per cell triangle the shell
/// touches, so at 8 cm or less the shell lying on flat ground already fills
/// the 50 and a step edge's contacts are dropped (the shell goes through).
pub const VERTICES: usize = 81;
/// Highest and lowest height a generated terrain reaches (m): [`Terrain::validate`]
/// keeps every kind inside ±this, so no height is ever clipped.
pub const MAX_HEIGHT_M: f64 = 3.0;
/// Contacts and constraint rows the terrain model makes room for (MJCF
/// `<size nconmax njmax>`; MuJoCo 2.2.2's defaults, 100 and 500, overflow:
/// the shell alone makes up to 50 contacts with the height field).
const NCONMAX: usize = 500;
const NJMAX: usize = 3000;
/// Depth of the height field's solid base below its lowest height (m).
const BASE_M: f64 = 0.1;

/// Relative chances of the generated kinds (any non-negative weights, not all 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KindWeights {
    pub rough: f64,
    pub stones: f64,
    pub stairs: f64,
    pub slope: f64,
}

impl Default for KindWeights {
    fn default() -> Self {
        KindWeights {
            rough: 1.0,
            stones: 1.0,
            stairs: 1.0,
            slope: 1.0,
        }
    }
}

/// Relative chances of where the robot lies on stairs (non-negative, not all 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StairWeights {
    /// On the flight: its centre above a tread in the middle of the flight.
    pub flight: f64,
    /// Across a step edge: a riser of the middle of the flight under its centre.
    pub edge: f64,
    /// At the foot of the flight: on the lower ground, the first riser beside it.
    pub foot: f64,
}

impl Default for StairWeights {
    fn default() -> Self {
        StairWeights {
            flight: 1.0,
            edge: 1.0,
            foot: 1.0,
        }
    }
}

/// Every range the terrain generator draws from. `[lo, hi]` pairs are uniform
/// intervals (counts: uniform integers, both ends included). Heights are
/// measured from the ground under the robot's start (the world origin), which
/// every kind but stones puts at z = 0. In JSON a missing key takes its
/// default, an unknown key is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Terrain {
    /// How often each kind is drawn.
    pub kinds: KindWeights,
    /// Rough ground: its largest height above or depth below the origin's
    /// ground anywhere on the terrain (m).
    pub rough_amplitude_m: [f64; 2],
    /// Rough ground: wavelength of its largest bumps and hollows (m); each
    /// further scale halves the wavelength and the amplitude.
    pub rough_wavelength_m: [f64; 2],
    /// Rough ground: number of scales (octaves) summed.
    pub rough_scales: usize,
    /// Stones: how many.
    pub stone_count: [usize; 2],
    /// Stones: radius of a dome, half the side of a block (m).
    pub stone_radius_m: [f64; 2],
    /// Stones: height (m).
    pub stone_height_m: [f64; 2],
    /// Stones: their centres lie within this distance of the origin (m).
    pub stone_spread_m: f64,
    /// Stones: chance that a stone is a flat-topped block, else a dome.
    pub stone_block_probability: f64,
    /// Stairs: rise of one step (m).
    pub stair_rise_m: [f64; 2],
    /// Stairs: tread of one step (m).
    pub stair_tread_m: [f64; 2],
    /// Stairs: number of steps of the flight.
    pub stair_steps: [usize; 2],
    /// Stairs: uphill direction, from world x (the body's long axis at the
    /// start) towards +y (degrees): 0 climbs along the body, 90 across it.
    pub stair_azimuth_deg: [f64; 2],
    /// Stairs: where the robot lies.
    pub stair_placement: StairWeights,
    /// Stairs, across an edge: distance of the riser from the origin along
    /// the uphill direction (m).
    pub stair_edge_offset_m: [f64; 2],
    /// Stairs, at the foot: distance of the first riser from the origin (m).
    pub stair_foot_distance_m: [f64; 2],
    /// Slope: inclination of the ground (degrees).
    pub slope_deg: [f64; 2],
    /// Slope: uphill direction from world x towards +y (degrees).
    pub slope_azimuth_deg: [f64; 2],
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain {
            kinds: KindWeights::default(),
            rough_amplitude_m: [0.02, 0.10],
            rough_wavelength_m: [0.4, 1.2],
            rough_scales: 3,
            stone_count: [3, 12],
            stone_radius_m: [0.05, 0.18],
            stone_height_m: [0.03, 0.12],
            stone_spread_m: 0.9,
            stone_block_probability: 0.5,
            stair_rise_m: [0.10, 0.18],
            stair_tread_m: [0.25, 0.35],
            stair_steps: [3, 6],
            stair_azimuth_deg: [0.0, 360.0],
            stair_placement: StairWeights::default(),
            stair_edge_offset_m: [-0.1, 0.1],
            stair_foot_distance_m: [0.3, 0.6],
            slope_deg: [5.0, 20.0],
            slope_azimuth_deg: [0.0, 360.0],
        }
    }
}

/// A one-line error unless `[lo, hi]` is finite and `min <= lo <= hi <= max`.
fn interval(name: &str, [lo, hi]: [f64; 2], min: f64, max: f64) -> std::result::Result<(), String> {
    if lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max {
        Ok(())
    } else {
        Err(format!(
            "terrain {name} must be an interval [lo, hi] with {min} <= lo <= hi <= {max}, got [{lo}, {hi}]"
        ))
    }
}

/// A one-line error unless every weight is finite and non-negative and one is positive.
fn weights(name: &str, w: &[(&str, f64)]) -> std::result::Result<(), String> {
    if let Some((k, v)) = w.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        return Err(format!(
            "terrain {name}.{k} must be a finite weight >= 0, got {v}"
        ));
    }
    if w.iter().all(|(_, v)| *v == 0.0) {
        return Err(format!(
            "terrain {name}: at least one weight must be above 0"
        ));
    }
    Ok(())
}

impl Terrain {
    /// A one-line error unless every range is finite, ordered and physical,
    /// and every kind stays within ±[`MAX_HEIGHT_M`] on the whole terrain.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let k = &self.kinds;
        weights(
            "kinds",
            &[
                ("rough", k.rough),
                ("stones", k.stones),
                ("stairs", k.stairs),
                ("slope", k.slope),
            ],
        )?;
        let p = &self.stair_placement;
        weights(
            "stair_placement",
            &[("flight", p.flight), ("edge", p.edge), ("foot", p.foot)],
        )?;
        interval("rough_amplitude_m", self.rough_amplitude_m, 0.0, 0.5)?;
        interval("rough_wavelength_m", self.rough_wavelength_m, 0.1, 4.0)?;
        if !(1..=6).contains(&self.rough_scales) {
            return Err(format!(
                "terrain rough_scales must be from 1 to 6, got {}",
                self.rough_scales
            ));
        }
        let [c0, c1] = self.stone_count;
        if !(c0 <= c1 && c1 <= MAX_STONES) {
            return Err(format!(
                "terrain stone_count must be an interval [lo, hi] with 0 <= lo <= hi <= {MAX_STONES}, got [{c0}, {c1}]"
            ));
        }
        interval("stone_radius_m", self.stone_radius_m, 0.01, 1.0)?;
        interval("stone_height_m", self.stone_height_m, 0.0, 0.5)?;
        interval("stone_spread_m", [self.stone_spread_m; 2], 0.0, HALF_SIDE_M)?;
        interval(
            "stone_block_probability",
            [self.stone_block_probability; 2],
            0.0,
            1.0,
        )?;
        interval("stair_rise_m", self.stair_rise_m, 0.0, 0.5)?;
        interval("stair_tread_m", self.stair_tread_m, 0.05, 2.0)?;
        let [s0, s1] = self.stair_steps;
        if !(1 <= s0 && s0 <= s1 && s1 <= 20) {
            return Err(format!(
                "terrain stair_steps must be an interval [lo, hi] with 1 <= lo <= hi <= 20, got [{s0}, {s1}]"
            ));
        }
        if s1 as f64 * self.stair_rise_m[1] > MAX_HEIGHT_M {
            return Err(format!(
                "terrain stairs reach {} m (stair_steps {s1} x stair_rise_m {}), more than the {MAX_HEIGHT_M} m the terrain holds",
                s1 as f64 * self.stair_rise_m[1],
                self.stair_rise_m[1]
            ));
        }
        interval("stair_azimuth_deg", self.stair_azimuth_deg, -360.0, 720.0)?;
        interval("stair_edge_offset_m", self.stair_edge_offset_m, -1.0, 1.0)?;
        interval(
            "stair_foot_distance_m",
            self.stair_foot_distance_m,
            0.0,
            1.5,
        )?;
        // The far corner of the terrain is √2·HALF_SIDE_M from the origin.
        let max_slope = (MAX_HEIGHT_M / (SQRT_2 * HALF_SIDE_M))
            .atan()
            .to_degrees()
            .floor();
        interval("slope_deg", self.slope_deg, 0.0, max_slope)?;
        interval("slope_azimuth_deg", self.slope_azimuth_deg, -360.0, 720.0)?;
        Ok(())
    }

    /// Reads ranges from the JSON object in file `path` (a missing key keeps
    /// its default, an unknown key is an error), checked by [`Terrain::validate`].
    pub fn from_file(path: &Path) -> Result<Terrain> {
        let text =
            crate::files::read_text(path, "the terrain ranges", crate::files::MAX_CONFIG_BYTES)?;
        let t: Terrain = serde_json::from_str(&text)
            .map_err(|e| Error::new(format!("{}: not terrain ranges: {e}", path.display())))?;
        t.validate()
            .map_err(|e| Error::new(format!("{}: {e}", path.display())))?;
        Ok(t)
    }
}

/// Most stones a terrain may hold.
pub const MAX_STONES: usize = 64;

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

    /// Writes this ground into the generated terrain's height field of
    /// `model` (a copy of a [`model`] built for [`Source::Generated`]).
    pub fn write(&self, model: &mut Model) {
        let hf = model
            .hfield_id(NAME)
            .expect("a generated terrain model has its height field");
        let data = model.hfield_data_mut(hf);
        for (v, (x, y)) in data.iter_mut().zip(grid_points()) {
            *v = stored(self.height(x, y));
        }
    }
}

impl Stairs {
    /// Height at world (x, y): the risers up to there, less those up to the
    /// origin (so the origin's ground is at 0).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let s = x * self.azimuth.cos() + y * self.azimuth.sin();
        self.risers_below(s) - self.risers_below(0.0)
    }

    /// Total rise of the risers at or below distance `s` uphill (m).
    fn risers_below(&self, s: f64) -> f64 {
        let n = ((s - self.first_riser_m) / self.tread_m).floor() + 1.0;
        n.clamp(0.0, self.steps as f64) * self.rise_m
    }
}

/// The generated terrain's vertices (x, y), in MuJoCo's order: row by row
/// from y = −[`HALF_SIDE_M`], each row from x = −[`HALF_SIDE_M`].
pub fn grid_points() -> impl Iterator<Item = (f64, f64)> {
    let step = 2.0 * HALF_SIDE_M / (VERTICES - 1) as f64;
    (0..VERTICES).flat_map(move |r| {
        (0..VERTICES).map(move |c| (c as f64 * step - HALF_SIDE_M, r as f64 * step - HALF_SIDE_M))
    })
}

/// A generated height (m) as the height field stores it: its fraction of the
/// way from −[`MAX_HEIGHT_M`] to +[`MAX_HEIGHT_M`].
fn stored(h: f64) -> f32 {
    ((h + MAX_HEIGHT_M) / (2.0 * MAX_HEIGHT_M)).clamp(0.0, 1.0) as f32
}

/// A user's own height map: a PNG (its grey levels, 0 the lowest) or a `.npy`
/// array of heights (float32 or float64, 2-D), as an image is seen from
/// above: its first row is the +y edge, its first column the −x edge. The
/// map is centred on the origin, where the robot falls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightMap {
    pub file: PathBuf,
    /// Extent along x and y (m).
    pub size_m: [f64; 2],
    /// A PNG: the height of its brightest level above its darkest (m). A
    /// `.npy` holds heights in metres; this scales them (1 keeps them).
    pub height_m: f64,
}

/// Most vertices along a side of a user's height map.
pub const MAX_MAP_VERTICES: usize = 2048;
/// Largest height map file read (bytes).
const MAX_MAP_BYTES: u64 = 64 << 20;

/// The formats of a height map file, by its first bytes.
enum MapFormat {
    Png,
    Npy,
}

impl HeightMap {
    /// A one-line error unless the size and height are usable (each side
    /// 2–100 m: the robot is 1 m long and rolls; the height 0–10 m).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let [x, y] = self.size_m;
        if !(x.is_finite()
            && y.is_finite()
            && (2.0..=100.0).contains(&x)
            && (2.0..=100.0).contains(&y))
        {
            return Err(format!(
                "terrain map size_m must be two sides from 2 to 100 m, got [{x}, {y}]"
            ));
        }
        let h = self.height_m;
        if !(h.is_finite() && (0.0..=10.0).contains(&h)) {
            return Err(format!(
                "terrain map height_m must be from 0 to 10 m, got {h}"
            ));
        }
        Ok(())
    }

    /// The file's bytes and its format (by its first bytes), or a one-line error.
    fn read(&self) -> Result<(Vec<u8>, MapFormat)> {
        let bytes = crate::files::read_limited(&self.file, "the height map", MAX_MAP_BYTES, None)?;
        let format = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            MapFormat::Png
        } else if bytes.starts_with(b"\x93NUMPY") {
            MapFormat::Npy
        } else {
            return Err(Error::new(format!(
                "height map {}: not a PNG or a .npy file",
                self.file.display()
            )));
        };
        Ok((bytes, format))
    }
}

/// The randomized task's ranges as the terrain task draws them: everything
/// but the slope, which the terrain makes as real inclined ground instead of
/// by tilting gravity.
pub fn randomization() -> crate::env::Randomization {
    crate::env::Randomization {
        slope_deg: [0.0, 0.0],
        ..crate::env::Randomization::default()
    }
}

/// Whether `model` is a terrain model of [`Source::Generated`]: one each
/// episode writes its [`Ground`] into.
pub fn is_generated(model: &Model) -> bool {
    model.hfield_id(NAME).is_some()
}

/// The model an environment of `cfg` runs on: the terrain model of
/// `mjcf` ([`Source::Generated`]) on the terrain task, else `mjcf` as it is.
pub fn task_model(mjcf: &Path, cfg: &crate::env::EnvConfig) -> Result<Model> {
    if cfg.terrain.is_some() {
        model(mjcf, &Source::Generated)
    } else {
        Ok(Model::from_xml_file(mjcf)?)
    }
}

/// Where a terrain model's heights come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Drawn per episode ([`Ground::draw`]): a [`VERTICES`]² field over
    /// ±[`HALF_SIDE_M`], flat at 0 until an episode writes its ground.
    Generated,
    /// One user's map for every episode.
    Map(HeightMap),
}

/// Where the first `<worldbody` tag outside comments starts, and where the
/// last `</worldbody>` starts.
fn worldbody(xml: &str) -> Option<(usize, usize)> {
    let mut i = 0;
    while i < xml.len() {
        let rest = &xml[i..];
        if rest.starts_with("<!--") {
            i += rest.find("-->")? + 3;
        } else if rest.starts_with("<worldbody") {
            let close = xml.rfind("</worldbody>").filter(|&c| c > i)?;
            return Some((i, close));
        } else {
            i += rest.chars().next().map_or(1, char::len_utf8);
        }
    }
    None
}

/// The robot MJCF `mjcf` with a height field under it: the terrain model.
///
/// The height field asset (and room for its contacts: `<size nconmax njmax>`) goes into
/// the robot's own MJCF text before its `<worldbody>`, and the geom that places it, in a fixed body of its own
/// (all three named [`NAME`]), at the end of the world body: every body,
/// joint and geom of the robot keeps its id. The model is compiled as if it
/// were `mjcf` itself, so the robot's relative asset paths still resolve. The
/// robot's `floor` geom stays but collides with nothing and is not drawn;
/// the height field geom takes its contact bits and friction. A generated
/// terrain starts flat at z = 0.
pub fn model(mjcf: &Path, source: &Source) -> Result<Model> {
    let xml = crate::files::read_text(mjcf, "the model", crate::files::MAX_MJCF_BYTES)?;
    let shown = mjcf.display();
    let (open, close) = worldbody(&xml)
        .ok_or_else(|| Error::new(format!("{shown}: no <worldbody> to put the terrain in")))?;
    let mut npy = None;
    let (hfield, pos_z) = match source {
        Source::Generated => (
            format!(
                r#"<hfield name="{NAME}" nrow="{VERTICES}" ncol="{VERTICES}" size="{HALF_SIDE_M} {HALF_SIDE_M} {} {BASE_M}"/>"#,
                2.0 * MAX_HEIGHT_M
            ),
            -MAX_HEIGHT_M,
        ),
        Source::Map(map) => {
            map.validate().map_err(Error::new)?;
            let [sx, sy] = map.size_m;
            let (bytes, format) = map.read()?;
            match format {
                MapFormat::Png => {
                    let abs = std::fs::canonicalize(&map.file).map_err(|e| {
                        Error::new(format!(
                            "height map {}: {}",
                            map.file.display(),
                            crate::error::io_cause(&e)
                        ))
                    })?;
                    let file = abs
                        .to_str()
                        .filter(|f| !f.contains(['"', '<', '&']))
                        .ok_or_else(|| {
                            Error::new(format!(
                                "height map {}: its path cannot be written into an MJCF",
                                map.file.display()
                            ))
                        })?;
                    (
                        format!(
                            r#"<hfield name="{MAP_NAME}" file="{file}" size="{} {} {} {BASE_M}"/>"#,
                            sx / 2.0,
                            sy / 2.0,
                            map.height_m.max(1e-6)
                        ),
                        0.0,
                    )
                }
                MapFormat::Npy => {
                    let grid = parse_npy(&bytes).map_err(|why| {
                        Error::new(format!("height map {}: {why}", map.file.display()))
                    })?;
                    let lo = grid.values.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = grid
                        .values
                        .iter()
                        .copied()
                        .fold(f64::NEG_INFINITY, f64::max);
                    let span = ((hi - lo) * map.height_m).max(1e-6);
                    let text = format!(
                        r#"<hfield name="{MAP_NAME}" nrow="{}" ncol="{}" size="{} {} {span} {BASE_M}"/>"#,
                        grid.rows,
                        grid.cols,
                        sx / 2.0,
                        sy / 2.0
                    );
                    let z = lo * map.height_m;
                    npy = Some((grid, lo, hi));
                    (text, z)
                }
            }
        }
    };
    let hfield_name = match source {
        Source::Generated => NAME,
        Source::Map(_) => MAP_NAME,
    };
    let text = format!(
        r#"{}<size nconmax="{NCONMAX}" njmax="{NJMAX}"/><asset>{hfield}</asset>{}<body name="{NAME}"><geom name="{NAME}" type="hfield" hfield="{hfield_name}" pos="0 0 {pos_z}" rgba="0.55 0.6 0.5 1"/></body>{}"#,
        &xml[..open],
        &xml[open..close],
        &xml[close..]
    );
    let mut m = Model::from_xml_str_at(&text, mjcf).map_err(|e| match source {
        Source::Map(map) => Error::new(format!("height map {}: {e}", map.file.display())),
        Source::Generated => e.into(),
    })?;
    let floor = m.require(ObjType::Geom, "floor")?;
    let geom = m.require(ObjType::Geom, NAME)?;
    let hf = m.geom_hfield(geom).ok_or_else(|| {
        Error::new(format!(
            "{shown}: the terrain's height field did not compile"
        ))
    })?;
    let (contype, conaffinity) = (m.geom_contype()[floor], m.geom_conaffinity()[floor]);
    m.geom_contype_mut()[geom] = contype;
    m.geom_conaffinity_mut()[geom] = conaffinity;
    m.geom_contype_mut()[floor] = 0;
    m.geom_conaffinity_mut()[floor] = 0;
    m.geom_rgba_mut()[4 * floor + 3] = 0.0;
    let friction: [f64; 3] = m.geom_friction()[3 * floor..3 * floor + 3]
        .try_into()
        .unwrap();
    m.geom_friction_mut()[3 * geom..3 * geom + 3].copy_from_slice(&friction);
    match (source, npy) {
        (Source::Generated, _) => m.hfield_data_mut(hf).fill(stored(0.0)),
        (Source::Map(_), Some((grid, lo, hi))) => {
            let (rows, cols) = (grid.rows, grid.cols);
            let data = m.hfield_data_mut(hf);
            // MuJoCo's row 0 is the −y edge, the array's the +y edge.
            for r in 0..rows {
                for c in 0..cols {
                    let v = grid.values[(rows - 1 - r) * cols + c];
                    data[r * cols + c] = if hi > lo {
                        ((v - lo) / (hi - lo)) as f32
                    } else {
                        0.0
                    };
                }
            }
        }
        (Source::Map(_), None) => {}
    }
    Ok(m)
}

/// Heights read from a `.npy` file, row after row as stored.
struct Grid {
    rows: usize,
    cols: usize,
    values: Vec<f64>,
}

/// Reads a 2-D float32 or float64 `.npy` array (C or Fortran order), or a
/// one-line error: not an array of that kind, too small (< 2 × 2) or too
/// large, cut short, or holding a NaN or infinity.
fn parse_npy(bytes: &[u8]) -> std::result::Result<Grid, String> {
    let bad = |why: &str| why.to_string();
    let (header_len, start) = match bytes.get(6) {
        Some(1) if bytes.len() >= 10 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        Some(2 | 3) if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad("not a .npy file of a known version")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("its .npy header is cut short"))?;
    let field = |key: &str| -> Option<&str> {
        let at = header.find(&format!("'{key}'"))? + key.len() + 2;
        let rest = header[at..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest)
    };
    let descr = field("descr")
        .and_then(|r| r.strip_prefix('\''))
        .and_then(|r| r.split('\'').next())
        .ok_or_else(|| bad("its .npy header has no dtype"))?;
    let width = match descr {
        "<f4" => 4,
        "<f8" => 8,
        other => {
            return Err(bad(&format!(
                "holds {other} values; a height map must be float32 or float64 (little-endian)"
            )))
        }
    };
    let fortran = field("fortran_order")
        .map(|r| r.starts_with("True"))
        .ok_or_else(|| bad("its .npy header has no fortran_order"))?;
    let shape: Vec<usize> = field("shape")
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split(')').next())
        .map(|s| {
            s.split(',')
                .map(str::trim)
                .filter(|t| !t.is_empty())
                .map(|t| t.parse::<usize>())
                .collect::<std::result::Result<Vec<_>, _>>()
        })
        .and_then(|r| r.ok())
        .ok_or_else(|| bad("its .npy header has no shape"))?;
    let [rows, cols] = shape[..] else {
        return Err(bad(&format!(
            "a height map must be a 2-D array, this one has shape {shape:?}"
        )));
    };
    if rows < 2 || cols < 2 || rows > MAX_MAP_VERTICES || cols > MAX_MAP_VERTICES {
        return Err(bad(&format!(
            "a height map must be from 2 x 2 to {MAX_MAP_VERTICES} x {MAX_MAP_VERTICES} values, this one is {rows} x {cols}"
        )));
    }
    let body = &bytes[start + header_len..];
    if body.len() != rows * cols * width {
        return Err(bad(&format!(
            "holds {} bytes of data, {rows} x {cols} values take {}",
            body.len(),
            rows * cols * width
        )));
    }
    let read: Vec<f64> = body
        .chunks_exact(width)
        .map(|b| match width {
            4 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
        .collect();
    if let Some(i) = read.iter().position(|v| !v.is_finite()) {
        return Err(bad(&format!(
            "value {i} is {}; every height must be finite",
            read[i]
        )));
    }
    let values = if fortran {
        (0..rows * cols)
            .map(|i| read[(i % cols) * rows + i / cols])
            .collect()
    } else {
        read
    };
    Ok(Grid { rows, cols, values })
}
