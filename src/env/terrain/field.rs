//! A generated terrain's parts (its height field, plane and spare geoms), the
//! height field's extent and resolution, and how a height is stored.

/// Name of the geom (and its body) that places the terrain's height field,
/// and of a generated terrain's height field asset.
pub const NAME: &str = "terrain";
/// Name of a generated terrain's plane, the robot's own `floor` (in the world
/// body): the ground of stones, stairs and slopes (moved and tilted per
/// episode), switched off on rough ground. Not a plane of the terrain's
/// body: MuJoCo 2.2.2 collides a body holding a plane with every other body
/// twice, once as a plane's body and once through the broad phase, so every
/// contact of every geom of that body came in two (measured: the shell at
/// rest on such a plane made 4 contacts, 2 at each point, where the floor
/// makes 2).
pub const PLANE: &str = "floor";
/// Spare geoms of a generated terrain, named [`solid_name`]: each episode
/// makes the ones it needs into the boxes of its steps and stone blocks and
/// the ellipsoids of its domes; the rest collide with nothing and are not
/// drawn. MuJoCo 2.2.2 loops over every pair of geoms of two touching
/// bodies, so each spare geom costs time on every step even when unused.
pub const SOLIDS: usize = 20;

/// Name of spare geom `i` (below [`SOLIDS`]) of a generated terrain.
pub fn solid_name(i: usize) -> String {
    format!("{NAME}_solid{i}")
}

/// Name of the height field asset of a user's map ([`Source::Map`](super::Source::Map)): one
/// the episodes never write into.
pub const MAP_NAME: &str = "terrain_map";
/// Half the side of the square a generated terrain covers, centred on the
/// world origin where the robot falls (m). Rocking and flipping carry the
/// robot up to about 2 m sideways; beyond the edge there is no ground.
pub const HALF_SIDE_M: f64 = 4.0;
/// Vertices along each side of a generated terrain's height field (rough
/// ground): 10 cm cells, which the rough ground's largest scales span many
/// of. The shell's contacts with it ([`crate::sim`]'s own test: hull
/// vertices below the surface, field vertices inside the hull) let a ridge
/// crossing under the shell between two vertices sink at most about 2.3 mm
/// before a vertex touches.
pub const VERTICES: usize = 81;
/// Highest and lowest height a generated terrain reaches (m): [`Terrain::validate`](super::Terrain::validate)
/// keeps every kind inside ±this, so no height is ever clipped.
pub const MAX_HEIGHT_M: f64 = 3.0;
/// Contacts and constraint rows the terrain model makes room for (MJCF
/// `<size nconmax njmax>`; MuJoCo 2.2.2's defaults, 100 and 500, overflow on
/// rough ground, where the shell alone makes up to 50 contacts with the
/// height field). Not more: MuJoCo sizes each state's stack by them
/// (26 MB here, 363 MB at 500 and 3000), and copying a state, as the MPC
/// oracle does for every look-ahead, copies the stack. Running out is
/// MuJoCo's warning, which ends the episode as unstable.
pub(super) const NCONMAX: usize = 200;
pub(super) const NJMAX: usize = 800;
/// Depth of the height field's solid base below its lowest height (m).
pub(super) const BASE_M: f64 = 0.1;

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
pub(super) fn stored(h: f64) -> f32 {
    ((h + MAX_HEIGHT_M) / (2.0 * MAX_HEIGHT_M)).clamp(0.0, 1.0) as f32
}
