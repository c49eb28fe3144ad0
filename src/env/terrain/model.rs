//! The terrain model: the robot's own MJCF with a height field asset and geom put into its text.

use super::field::*;
use super::heightmap::*;
use crate::error::{Error, Result};
use crate::sim::{Model, ObjType};
use std::path::Path;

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
/// episode writes its [`Ground`](super::Ground) into.
pub fn is_generated(model: &Model) -> bool {
    model.hfield_id(NAME).is_some()
}

/// Colour of the terrain's geoms.
const COLOUR: &str = "0.35 0.5 0.25 1";

/// [`COLOUR`] as MuJoCo's rgba.
fn colour() -> [f32; 4] {
    let mut rgba = [0.0f32; 4];
    for (c, v) in rgba.iter_mut().zip(COLOUR.split(' ')) {
        *c = v.parse().expect("COLOUR is four numbers");
    }
    rgba
}
/// Height at which a spare geom waits, far below any ground (m).
const PARKED_Z_M: f64 = -50.0;
/// The identity rotation (w, x, y, z).
pub(super) const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

/// Sets geom `geom`'s contact bits to `(contype, conaffinity)`: (0, 0) turns
/// it off and hides it, any other bits turn it on and show it.
pub(super) fn switch(m: &mut Model, geom: usize, (contype, conaffinity): (i32, i32)) {
    m.geom_contype_mut()[geom] = contype;
    m.geom_conaffinity_mut()[geom] = conaffinity;
    m.geom_rgba_mut()[4 * geom + 3] = if contype == 0 && conaffinity == 0 {
        0.0
    } else {
        1.0
    };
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
    /// Drawn per episode ([`Ground::draw`](super::Ground::draw)): a [`VERTICES`]² field over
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
/// ground takes the robot's `floor`'s contact bits and friction. A user's map
/// is the height field alone: the floor collides with nothing there and is
/// not drawn. A generated terrain's body also holds [`SOLIDS`] spare geoms,
/// its plane is the robot's floor ([`PLANE`]; why not a plane of its own:
/// there), and its model collides convex shapes at several points
/// (`mjENBL_MULTICCD`); it starts flat at z = 0, on the floor, with the height
/// field and the spare geoms off (each episode's
/// [`Ground::write`](super::Ground::write) turns on what it uses).
pub fn model(mjcf: &Path, source: &Source) -> Result<Model> {
    let xml = crate::files::read_text(mjcf, "the model", crate::files::MAX_MJCF_BYTES)?;
    model_from_text(&xml, mjcf, source)
}

/// [`model`] of the MJCF text `xml` (a log's attachment, say), whose relative
/// asset paths are taken from `at`'s directory and which errors name as `at`.
pub fn model_from_text(xml: &str, at: &Path, source: &Source) -> Result<Model> {
    let (mjcf, shown) = (at, at.display());
    let (open, close) = worldbody(xml)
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
    // A generated terrain's spare geoms: compiled off the body's origin, so
    // that their poses are theirs to change (`set_geom_pose`).
    let spares = match source {
        Source::Generated => (0..SOLIDS)
            .map(|i| {
                format!(
                    r#"<geom name="{}" type="box" size="0.01 0.01 0.01" pos="0 0 {PARKED_Z_M}" rgba="{COLOUR}"/>"#,
                    solid_name(i)
                )
            })
            .collect(),
        Source::Map(_) => String::new(),
    };
    let text = format!(
        r#"{}<size nconmax="{NCONMAX}" njmax="{NJMAX}"/><asset>{hfield}</asset>{}<body name="{NAME}"><geom name="{NAME}" type="hfield" hfield="{hfield_name}" pos="0 0 {pos_z}" rgba="{COLOUR}"/>{spares}</body>{}"#,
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
    switch(&mut m, geom, (contype, conaffinity));
    let friction: [f64; 3] = m.geom_friction()[3 * floor..3 * floor + 3]
        .try_into()
        .unwrap();
    m.geom_friction_mut()[3 * geom..3 * geom + 3].copy_from_slice(&friction);
    if let Source::Map(_) = source {
        switch(&mut m, floor, (0, 0));
    }
    match (source, npy) {
        (Source::Generated, _) => {
            m.hfield_data_mut(hf).fill(stored(0.0));
            // The flat start: the floor, at z = 0, is the terrain's plane,
            // drawn as the terrain and as large; the height field and the
            // spare geoms are off.
            let plane = m.require(ObjType::Geom, PLANE)?;
            m.set_geom_pose(plane, [0.0; 3], IDENTITY);
            m.geom_size_mut()[3 * plane..3 * plane + 2].fill(HALF_SIDE_M);
            m.geom_rgba_mut()[4 * plane..4 * plane + 4].copy_from_slice(&colour());
            switch(&mut m, geom, (0, 0));
            for i in 0..SOLIDS {
                let solid = m.require(ObjType::Geom, &solid_name(i))?;
                m.geom_friction_mut()[3 * solid..3 * solid + 3].copy_from_slice(&friction);
                switch(&mut m, solid, (0, 0));
            }
            // Several contacts where the shell lies on a step's or block's face.
            m.enable_multiccd();
        }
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
