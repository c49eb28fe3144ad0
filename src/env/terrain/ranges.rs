//! [`Terrain`]: every range the terrain task draws from, in one struct.

use super::field::*;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::SQRT_2;
use std::path::Path;

/// Most stones a terrain may hold: one spare geom each.
pub const MAX_STONES: usize = SOLIDS;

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
        if !(1 <= s0 && s0 <= s1 && s1 <= SOLIDS) {
            return Err(format!(
                "terrain stair_steps must be an interval [lo, hi] with 1 <= lo <= hi <= {SOLIDS}, got [{s0}, {s1}]"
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
        let value = crate::files::read_json_object(
            path,
            "the terrain ranges",
            crate::files::MAX_CONFIG_BYTES,
        )?;
        let t: Terrain = serde_json::from_value(value)
            .map_err(|e| Error::new(format!("{}: not terrain ranges: {e}", path.display())))?;
        t.validate()
            .map_err(|e| Error::new(format!("{}: {e}", path.display())))?;
        Ok(t)
    }
}
