//! Terrain: the ground the robot falls on, as a MuJoCo height field — rough
//! ground, stones, stairs, real slopes, or a user's own height map — every
//! range in one struct, [`Terrain`], every draw from the episode's seed
//! ([`Ground::draw`]). Definitions: `docs/task.md`, "The terrain task".
//!
//! MuJoCo 2.2.2 cannot add a geom to a compiled model, so the terrain model
//! is compiled from the robot's own MJCF with a height field asset and geom
//! put into its text ([`model`]); the robot's `floor` plane is the plane of
//! stones, stairs and slopes, and is off on rough ground. Each episode writes its heights
//! into its own model copy ([`Ground::write`], through
//! [`crate::sim::Data::use_changed_model`]): the shared terrain model, other
//! episodes and other threads never see them.
//!
//! The files: `ranges.rs` (the struct of ranges), `ground.rs` (an episode's
//! draw), `field.rs` (the height field's extent and resolution),
//! `heightmap.rs` (a user's map), `model.rs` (the terrain model).

mod field;
mod ground;
mod heightmap;
mod model;
mod ranges;

pub use field::*;
pub use ground::*;
pub use heightmap::*;
pub use model::*;
pub use ranges::*;
