//! Terrain on the real model: every draw stays in its ranges, the same seed
//! gives the same ground and other seeds other grounds, nothing of an
//! episode's ground leaks into the shared model, another episode or another
//! thread, the shell collides with a step edge and with a bump and comes to
//! rest where geometry says, and a user's height map loads while a bad one
//! gets a one-line error.

use shellflip::env::terrain::{
    self, grid_points, solid_name, Ground, HeightMap, Kind, Placement, Source, Stairs, Terrain,
    Wave, MAP_NAME, MAX_HEIGHT_M, NAME, PLANE, SOLIDS, VERTICES,
};
use shellflip::eval::episode_seed;
use shellflip::robot::Robot;
use shellflip::sim::{Data, GeomKind, Model, ObjType};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

mod common;
use common::{load, shellflip, MJCF};

/// The terrain model of the project's robot, generated kind.
fn terrain_model() -> Model {
    terrain::model(Path::new(MJCF), &Source::Generated).expect("the terrain model compiles")
}

fn within(v: f64, [lo, hi]: [f64; 2], what: &str) {
    assert!(v >= lo && v <= hi, "{what} = {v} outside [{lo}, {hi}]");
}

/// Everything a ground writes into a terrain model: the height field's
/// heights, and the shape, place and contact bits of the plane and of every
/// spare geom.
fn written_ground(m: &Model) -> Vec<f64> {
    let hf = m.hfield_id(NAME).unwrap();
    let mut v: Vec<f64> = m.hfield_data(hf).iter().map(|&h| h as f64).collect();
    let parts = std::iter::once(PLANE.to_string()).chain((0..SOLIDS).map(solid_name));
    for name in std::iter::once(NAME.to_string()).chain(parts) {
        let g = m.require(ObjType::Geom, &name).unwrap();
        let info = m.geom(g);
        v.extend(info.size.iter().chain(&info.pos).chain(&info.quat));
        v.push(m.geom_contype()[g] as f64);
        v.push(m.geom_conaffinity()[g] as f64);
        v.push(m.geom_rbound()[g]);
        v.push(f64::from(u8::from(info.kind == GeomKind::Box)));
    }
    v
}

/// Whether geom `g` is a part of the terrain (its height field, plane or a spare geom).
fn is_terrain(model: &Model, g: usize) -> bool {
    Some(model.geom_body(g)) == model.id(ObjType::Body, NAME)
        || Some(g) == model.id(ObjType::Geom, PLANE)
}

/// Height of the terrain at (x, y) as the height field of `model` stores
/// it, at the nearest vertex (m).
fn stored_height(model: &Model, x: f64, y: f64) -> f64 {
    let geom = model.require(ObjType::Geom, NAME).unwrap();
    let hf = model.geom_hfield(geom).unwrap();
    let (rows, cols) = model.hfield_shape(hf);
    let s = model.hfield_size(hf);
    let c = ((x + s[0]) / (2.0 * s[0]) * (cols - 1) as f64).round() as usize;
    let r = ((y + s[1]) / (2.0 * s[1]) * (rows - 1) as f64).round() as usize;
    model.geom(geom).pos[2] + s[2] * model.hfield_data(hf)[r * cols + c] as f64
}

#[test]
fn draws_respect_every_range_and_reach_every_kind() {
    let t = Terrain::default();
    t.validate().unwrap();
    let mut seen = std::collections::HashMap::new();
    for i in 0..400 {
        let g = Ground::draw(&t, episode_seed(5, i));
        *seen.entry(g.kind()).or_insert(0) += 1;
        let heights: Vec<f64> = grid_points().map(|(x, y)| g.height(x, y)).collect();
        let peak = heights.iter().map(|h| h.abs()).fold(0.0, f64::max);
        assert!(peak <= MAX_HEIGHT_M, "{g:?} reaches {peak} m");
        match &g {
            Ground::Rough { waves, .. } => {
                assert_eq!(waves.len(), 3 * t.rough_scales);
                assert!(g.height(0.0, 0.0).abs() < 1e-12);
                within(peak, t.rough_amplitude_m, "rough amplitude");
                let longest = waves
                    .iter()
                    .map(|w| 2.0 * PI / w.wavenumber)
                    .fold(0.0, f64::max);
                within(longest, t.rough_wavelength_m, "rough wavelength");
            }
            Ground::Stones { stones } => {
                within(
                    stones.len() as f64,
                    [t.stone_count[0] as f64, t.stone_count[1] as f64],
                    "stones",
                );
                for s in stones {
                    within(s.radius_m, t.stone_radius_m, "stone radius");
                    within(s.height_m, t.stone_height_m, "stone height");
                    let r = (s.centre_m[0].powi(2) + s.centre_m[1].powi(2)).sqrt();
                    within(r, [0.0, t.stone_spread_m], "stone distance");
                }
                let top = t.stone_height_m[1];
                assert!(heights.iter().all(|&h| (0.0..=top).contains(&h)));
            }
            Ground::Stairs(s) => {
                within(s.rise_m, t.stair_rise_m, "rise");
                within(s.tread_m, t.stair_tread_m, "tread");
                within(
                    s.steps as f64,
                    [t.stair_steps[0] as f64, t.stair_steps[1] as f64],
                    "steps",
                );
                assert!(g.height(0.0, 0.0).abs() < 1e-12);
                // Every height is a whole number of rises.
                for &h in &heights {
                    let n = h / s.rise_m;
                    assert!((n - n.round()).abs() < 1e-9, "{h} is not a number of rises");
                }
                // Uphill: one tread further up is one rise higher, on the flight.
                let (c, sn) = (s.azimuth.cos(), s.azimuth.sin());
                let a = s.first_riser_m + 0.5 * s.tread_m;
                let b = a + s.tread_m;
                if s.steps >= 2 {
                    let rise = g.height(b * c, b * sn) - g.height(a * c, a * sn);
                    assert!((rise - s.rise_m).abs() < 1e-9, "{s:?}: {rise}");
                }
                match s.placement {
                    Placement::Foot => {
                        within(s.first_riser_m, t.stair_foot_distance_m, "foot distance")
                    }
                    Placement::Edge => {
                        let edge = s.first_riser_m + (s.steps / 2) as f64 * s.tread_m;
                        within(edge, t.stair_edge_offset_m, "edge offset");
                    }
                    Placement::Flight => {
                        // The origin is on a tread of the flight, not below or above it.
                        assert!(s.first_riser_m <= 0.0);
                        assert!(s.first_riser_m + s.steps as f64 * s.tread_m > 0.0);
                    }
                }
            }
            Ground::Slope { slope, azimuth } => {
                within(slope.to_degrees(), t.slope_deg, "slope");
                let d = 0.5;
                let rise = g.height(d * azimuth.cos(), d * azimuth.sin());
                assert!((rise - d * slope.tan()).abs() < 1e-12);
                // Level across the uphill direction.
                let across = g.height(-d * azimuth.sin(), d * azimuth.cos());
                assert!(across.abs() < 1e-12);
            }
        }
    }
    for k in Kind::ALL {
        let n = seen.get(&k).copied().unwrap_or(0);
        assert!(n > 60, "{} drawn {n} times of 400", k.name());
    }
}

#[test]
fn same_seed_same_ground_other_seeds_other_grounds() {
    let t = Terrain::default();
    let model = terrain_model();
    let written = |seed: u64| {
        let mut m = model.try_clone().unwrap();
        Ground::draw(&t, seed).write(&mut m);
        written_ground(&m)
    };
    for seed in [0, 7, 123_456] {
        assert_eq!(Ground::draw(&t, seed), Ground::draw(&t, seed));
        assert_eq!(written(seed), written(seed));
    }
    let grounds: Vec<Vec<f64>> = (0..20).map(|i| written(episode_seed(1, i))).collect();
    for i in 0..grounds.len() {
        for j in i + 1..grounds.len() {
            assert_ne!(
                grounds[i], grounds[j],
                "episodes {i} and {j} share a ground"
            );
        }
    }
}

#[test]
fn the_ground_collides_where_its_heights_say() {
    let model = terrain_model();
    let hf = model.hfield_id(NAME).unwrap();
    assert_eq!(model.hfield_shape(hf), (VERTICES, VERTICES));
    // A fresh terrain model's height field is flat at z = 0 (and off: the
    // plane at z = 0 is the ground).
    assert!(grid_points().all(|(x, y)| stored_height(&model, x, y).abs() < 1e-6));
    let robot = Robot::new(&model).unwrap();
    let t = Terrain::default();
    let mut kinds = std::collections::HashSet::new();
    let mut checked = 0;
    for i in 0..24 {
        let g = Ground::draw(&t, episode_seed(2, i));
        kinds.insert(g.kind());
        let mut d = Data::new(&model).unwrap();
        d.use_changed_model(|m| g.write(m)).unwrap();
        // The robot out of the way, then a ray down from 5 m: where it first
        // meets the terrain is the ground's height there.
        d.reset_keyframe(robot.key_inverted).unwrap();
        d.qpos_mut()[robot.root_qpos] = 100.0;
        d.forward().unwrap();
        let points: Vec<(f64, f64)> = match g.kind() {
            // The height field is exact at its vertices only.
            Kind::Rough => grid_points()
                .filter(|(x, y)| x.abs() <= 2.0 && y.abs() <= 2.0)
                .step_by(7)
                .collect(),
            _ => (0..41 * 41)
                .map(|k| {
                    (
                        (k % 41) as f64 * 0.1 - 2.0,
                        (k / 41) as f64 * 0.1 - 2.0 + 0.013,
                    )
                })
                .collect(),
        };
        for (x, y) in points {
            let want = g.height(x, y);
            // Skip an edge (a riser, a block's side): within 1 cm the height jumps.
            let near = [(0.01, 0.0), (-0.01, 0.0), (0.0, 0.01), (0.0, -0.01)]
                .map(|(dx, dy)| g.height(x + dx, y + dy));
            if g.kind() != Kind::Rough && near.iter().any(|h| (h - want).abs() > 1e-3) {
                continue;
            }
            let (dist, geom) = d
                .ray([x, y, 5.0], [0.0, 0.0, -1.0])
                .unwrap()
                .unwrap_or_else(|| panic!("{g:?}: no ground under ({x}, {y})"));
            assert!(is_terrain(&model, geom), "the ray met geom {geom}");
            assert!(
                (5.0 - dist - want).abs() < 1e-4,
                "{:?} at ({x}, {y}): the ground is at {} for {want}",
                g.kind(),
                5.0 - dist
            );
            checked += 1;
        }
    }
    assert_eq!(kinds.len(), Kind::ALL.len(), "24 draws reach every kind");
    assert!(checked > 10_000, "{checked} points checked");
}

#[test]
fn no_ground_leaks_across_episodes_threads_or_into_the_shared_model() {
    let model = terrain_model();
    let flat = written_ground(&model);
    let t = Terrain::default();
    let (a, b) = (Ground::draw(&t, 11), Ground::draw(&t, 12));
    // What each ground writes into a fresh copy.
    let fresh = |g: &Ground| {
        let mut m = model.try_clone().unwrap();
        g.write(&mut m);
        written_ground(&m)
    };
    let (want_a, want_b) = (fresh(&a), fresh(&b));
    assert_ne!(want_a, want_b);
    // Two states on one model, each with its own ground.
    let mut da = Data::new(&model).unwrap();
    let mut db = Data::new(&model).unwrap();
    da.use_changed_model(|m| a.write(m)).unwrap();
    db.use_changed_model(|m| b.write(m)).unwrap();
    assert_eq!(written_ground(da.physics_model()), want_a);
    assert_eq!(written_ground(db.physics_model()), want_b);
    assert_eq!(written_ground(&model), flat);
    // Later episodes of `da` keep nothing of earlier grounds: rough ground
    // turns the plane off, stairs move it and use many spare geoms, stones
    // fewer, a slope none.
    let of = |kind: Kind| {
        (0..80)
            .map(|i| Ground::draw(&t, episode_seed(9, i)))
            .find(|g| g.kind() == kind)
            .unwrap()
    };
    for g in [
        of(Kind::Rough),
        of(Kind::Stairs),
        of(Kind::Stones),
        of(Kind::Slope),
    ] {
        da.use_changed_model(|m| g.write(m)).unwrap();
        assert_eq!(
            written_ground(da.physics_model()),
            fresh(&g),
            "{:?}",
            g.kind()
        );
    }
    // Threads: the same grounds, built at once on two threads, step the same.
    let settle = |g: &Ground| {
        let mut d = Data::new(&model).unwrap();
        d.use_changed_model(|m| g.write(m)).unwrap();
        let key = model.require(ObjType::Key, "inverted").unwrap();
        d.reset_keyframe(key).unwrap();
        for _ in 0..200 {
            d.step().unwrap();
        }
        d.qpos().to_vec()
    };
    let (alone_a, alone_b) = (settle(&a), settle(&b));
    let (par_a, par_b) = std::thread::scope(|s| {
        let ta = s.spawn(|| settle(&a));
        let tb = s.spawn(|| settle(&b));
        (ta.join().unwrap(), tb.join().unwrap())
    });
    assert_eq!(alone_a, par_a);
    assert_eq!(alone_b, par_b);
    assert_ne!(alone_a, alone_b);
    assert_eq!(written_ground(&model), flat);
}

/// Lays the inverted robot on `ground`, servos holding the legs, moved by
/// `shift` (m, world x y z) from its keyframe, for `seconds`; returns the
/// positions and the contacts.
/// A contact: its two geoms, its point and its normal force.
type Touch = (usize, usize, [f64; 3], f64);

fn rest_on(
    model: &Model,
    robot: &Robot,
    ground: &Ground,
    shift: [f64; 3],
    seconds: f64,
) -> (Vec<f64>, Vec<Touch>) {
    let mut d = Data::new(model).unwrap();
    d.use_changed_model(|m| ground.write(m)).unwrap();
    d.reset_keyframe(robot.key_inverted).unwrap();
    for (q, s) in d.qpos_mut()[robot.root_qpos..robot.root_qpos + 3]
        .iter_mut()
        .zip(shift)
    {
        *q += s;
    }
    let steps = (seconds / model.timestep()).round() as usize;
    for _ in 0..steps {
        d.step().unwrap();
        assert_eq!(d.warning_count(), 0, "{:?}", d.warnings());
    }
    let contacts: Vec<Touch> = (0..d.ncon())
        .map(|i| {
            let c = d.contact(i).unwrap();
            (c.geom1, c.geom2, c.pos, c.normal_force)
        })
        .collect();
    // MuJoCo keeps at most 50 contacts per pair of geoms (mjMAXCONPAIR):
    // a pair at the cap may have lost the contacts that matter.
    for g in (0..model.ngeom()).filter(|&g| is_terrain(model, g)) {
        for r in 0..model.ngeom() {
            let pair = contacts
                .iter()
                .filter(|t| (t.0, t.1) == (g, r) || (t.0, t.1) == (r, g))
                .count();
            assert!(
                pair < 50,
                "{pair} contacts of geoms {g} and {r}: at MuJoCo's cap"
            );
        }
    }
    (d.qpos().to_vec(), contacts)
}

/// The contacts between the shell and the terrain: (point, normal force).
fn shell_terrain(model: &Model, robot: &Robot, contacts: &[Touch]) -> Vec<([f64; 3], f64)> {
    contacts
        .iter()
        .filter(|(a, b, _, _)| {
            (*a == robot.shell_geom && is_terrain(model, *b))
                || (*b == robot.shell_geom && is_terrain(model, *a))
        })
        .map(|&(_, _, p, f)| (p, f))
        .collect()
}

#[test]
fn flat_terrain_holds_the_robot_as_the_floor_does() {
    let (plain, plain_robot) = load();
    let model = terrain_model();
    let robot = Robot::new(&model).unwrap();
    // Same parts, same ids: the terrain's geoms come after the robot's.
    assert_eq!(robot.shell_geom, plain_robot.shell_geom);
    assert_eq!(robot.foot_geoms, plain_robot.foot_geoms);
    assert_eq!(model.nq(), plain.nq());
    // The robot's own mass and rocking, not the terrain's: the ground's body
    // (the height field alone weighs tonnes as MuJoCo computes it) is not the
    // robot, whose energy the reward shapes.
    assert_eq!(robot.mass(&model), plain_robot.mass(&plain));
    let (r, p) = (
        robot.rolling(&model).unwrap(),
        plain_robot.rolling(&plain).unwrap(),
    );
    assert!(
        (r.mass - p.mass).abs() < 1e-12 && (r.inertia_contact - p.inertia_contact).abs() < 1e-9
    );
    assert!((r.com_below_centre - p.com_below_centre).abs() < 1e-9);
    // Standing and lying inverted, on the terrain's flat plane as on the floor.
    assert!((robot.standing_centre_z - plain_robot.standing_centre_z).abs() < 1e-3);
    let flat = Ground::Slope {
        slope: 0.0,
        azimuth: 0.0,
    };
    let (q, c) = rest_on(&model, &robot, &flat, [0.0; 3], 1.0);
    let mut d = Data::new(&plain).unwrap();
    d.reset_keyframe(plain_robot.key_inverted).unwrap();
    for _ in 0..500 {
        d.step().unwrap();
    }
    let z = d.qpos()[plain_robot.root_qpos + 2];
    assert!(
        (q[robot.root_qpos + 2] - z).abs() < 1e-3,
        "{} on the terrain, {z} on the floor",
        q[robot.root_qpos + 2]
    );
    // The flat ground is the floor, and the only ground touched.
    assert!(c
        .iter()
        .any(|t| t.0 == robot.floor_geom || t.1 == robot.floor_geom));
    assert!(c.iter().all(|t| {
        let other = if t.0 == robot.shell_geom { t.1 } else { t.0 };
        other == robot.floor_geom || !is_terrain(&model, other)
    }));
}

/// The roll φ every control step (20 ms) of the robot rocking freely from
/// its inverted rest, set rolling at 1.5 rad/s (without slip), legs held
/// straight, on `ground` (or on `model`'s own floor).
fn free_rocking(model: &Model, robot: &Robot, ground: Option<&Ground>, seconds: f64) -> Vec<f64> {
    let mut d = Data::new(model).unwrap();
    if let Some(g) = ground {
        d.use_changed_model(|m| g.write(m)).unwrap();
    }
    d.reset_keyframe(robot.key_inverted).unwrap();
    for _ in 0..500 {
        d.step().unwrap();
    }
    d.qvel_mut().fill(0.0);
    d.qvel_mut()[robot.root_dof + 3] = 1.5;
    d.qvel_mut()[robot.root_dof + 1] = -robot.arc_radius * 1.5;
    let per_step = (0.02 / model.timestep()).round() as usize;
    let mut phi = Vec::new();
    for _ in 0..(seconds / 0.02).round() as usize {
        for _ in 0..per_step {
            d.step().unwrap();
        }
        assert_eq!(d.warning_count(), 0, "{:?}", d.warnings());
        phi.push(shellflip::env::measure(robot, &d).unwrap().phi);
    }
    phi
}

#[test]
fn the_shell_rocks_on_a_flat_height_field_as_on_the_floor() {
    // Rolling over a height field's cells, the shell touches it through our
    // own contact test (hull vertices below the surface, rising field
    // vertices in the hull, three kept by the rule of MuJoCo's plane;
    // src/sim/collide.rs): flat, it must rock as on the floor, with no drag
    // or catch from the cells it rolls across (measured: within 3.4 % of
    // the amplitude over 6 s; with four kept as far apart as they go and
    // every field vertex in the hull counted, 15 %, the amplitude decaying
    // faster).
    let (plain, plain_robot) = load();
    let model = terrain_model();
    let robot = Robot::new(&model).unwrap();
    let flat = Ground::Rough {
        waves: vec![],
        origin_m: 0.0,
    };
    let on_floor = free_rocking(&plain, &plain_robot, None, 6.0);
    let on_field = free_rocking(&model, &robot, Some(&flat), 6.0);
    // The terrain's own flat plane is the floor itself: the same, bit for bit.
    let on_plane = free_rocking(
        &model,
        &robot,
        Some(&Ground::Slope {
            slope: 0.0,
            azimuth: 0.0,
        }),
        6.0,
    );
    assert_eq!(on_plane, on_floor);
    let amplitude = on_floor.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    assert!(amplitude > 0.3, "it rocks: {amplitude} rad");
    let worst = on_floor
        .iter()
        .zip(&on_field)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.04 * amplitude,
        "rocking on the flat height field departs from the floor's by {worst} rad (amplitude {amplitude})"
    );
}

#[test]
fn the_shell_rests_on_a_bump_at_its_height() {
    let model = terrain_model();
    let robot = Robot::new(&model).unwrap();
    let flat = Ground::Slope {
        slope: 0.0,
        azimuth: 0.0,
    };
    // Two crests across the body, 8 cm high, under its bottom line at
    // x = ±0.4 m, a trough at the origin: 0.04·cos(2πx/0.8 + π) + 0.04.
    let bump = Ground::Rough {
        waves: vec![Wave {
            amplitude_m: 0.04,
            wavenumber: 2.0 * PI / 0.8,
            direction: 0.0,
            phase: PI,
        }],
        origin_m: -0.04,
    };
    assert!(bump.height(0.0, 0.0).abs() < 1e-12);
    assert!((bump.height(0.4, 0.3) - 0.08).abs() < 1e-12);
    let (q_flat, c_flat) = rest_on(&model, &robot, &flat, [0.0; 3], 1.5);
    let (q_bump, c_bump) = rest_on(&model, &robot, &bump, [0.0, 0.0, 0.085], 1.5);
    for (q, c) in [(&q_flat, &c_flat), (&q_bump, &c_bump)] {
        let touch = shell_terrain(&model, &robot, c);
        assert!(!touch.is_empty(), "the shell touches the terrain");
        let weight: f64 = touch.iter().map(|t| t.1).sum();
        // It lies on the shell, so the terrain carries about its weight (5 kg).
        assert!(
            (weight - 5.0 * 9.81).abs() < 5.0,
            "terrain carries {weight} N"
        );
        assert!(
            q[robot.root_qpos + 1].abs() < 0.02,
            "rolled off to y = {}",
            q[robot.root_qpos + 1]
        );
    }
    let lift = q_bump[robot.root_qpos + 2] - q_flat[robot.root_qpos + 2];
    assert!((lift - 0.08).abs() < 0.003, "lifted by {lift} m");
    for (p, _) in shell_terrain(&model, &robot, &c_bump) {
        assert!(
            (p[2] - 0.08).abs() < 0.005 && p[1].abs() < 0.05,
            "contact at {p:?}"
        );
    }
}

#[test]
fn the_shell_collides_with_a_step_edge() {
    let model = terrain_model();
    let robot = Robot::new(&model).unwrap();
    // The step's box: the first spare geom.
    let geom = model.require(ObjType::Geom, &solid_name(0)).unwrap();
    // A 15 cm step beside the shell, climbing across it (world +y), its
    // vertical riser at y = 0.3 m.
    let (rise, edge) = (0.15, 0.3);
    let step = Ground::Stairs(Stairs {
        placement: Placement::Foot,
        rise_m: rise,
        tread_m: 1.0,
        steps: 1,
        azimuth: PI / 2.0,
        first_riser_m: edge,
    });
    // The arc (radius R, its centre R above the lower ground) touches the
    // edge's top when its centre is sqrt(R² − (R − rise)²) short of it.
    let r = robot.arc_radius;
    let touching = edge - (r * r - (r - rise).powi(2)).sqrt();
    let mut d = Data::new(&model).unwrap();
    d.use_changed_model(|m| step.write(m)).unwrap();
    // Lying on the lower ground 5 mm short of touching: no contact with the edge.
    // 1 cm past it: the edge's top is inside the arc.
    let edge_contacts = |d: &mut Data, y: f64| {
        d.reset_keyframe(robot.key_inverted).unwrap();
        d.qpos_mut()[robot.root_qpos + 1] = y;
        d.forward().unwrap();
        (0..d.ncon())
            .map(|i| d.contact(i).unwrap())
            .filter(|c| {
                (c.geom1, c.geom2) == (geom, robot.shell_geom)
                    || (c.geom1, c.geom2) == (robot.shell_geom, geom)
            })
            .filter(|c| c.pos[2] > 0.05)
            .map(|c| (c.pos, c.dist))
            .collect::<Vec<_>>()
    };
    assert!(edge_contacts(&mut d, touching - 0.005).is_empty());
    let hits = edge_contacts(&mut d, touching + 0.01);
    assert!(!hits.is_empty(), "the arc passes through the edge");
    for (p, dist) in &hits {
        assert!(
            (p[1] - edge).abs() < 0.02 && p[2] < rise + 0.01,
            "contact at {p:?}"
        );
        assert!(*dist < 0.0 && *dist > -0.01, "depth {dist}");
    }
    // Let go there, the edge pushes the shell away from it: it never gets
    // through, and it rocks back to lean on the edge again.
    let mut y_min = f64::MAX;
    let mut leaned = false;
    for i in 0..1500 {
        d.step().unwrap();
        let y = d.qpos()[robot.root_qpos + 1];
        y_min = y_min.min(y);
        assert!(
            y < touching + 0.011,
            "at step {i} the shell is at y = {y}, into the edge"
        );
        leaned |= i > 100 && edge_contacts_now(&d, geom, robot.shell_geom);
    }
    assert!(
        y_min < touching - 0.01,
        "the edge did not push: y_min {y_min}"
    );
    assert!(leaned, "never leaned on the edge again");
}

/// Whether the shell touches the terrain above 5 cm now.
fn edge_contacts_now(d: &Data, geom: usize, shell: usize) -> bool {
    (0..d.ncon()).map(|i| d.contact(i).unwrap()).any(|c| {
        ((c.geom1, c.geom2) == (geom, shell) || (c.geom1, c.geom2) == (shell, geom))
            && c.pos[2] > 0.05
    })
}

/// A temporary directory for this test's files, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        let d =
            std::env::temp_dir().join(format!("shellflip-terrain-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        Scratch(d)
    }
    fn file(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A `.npy` file of float32 values in C order.
fn npy(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for v in values {
        out.extend(v.to_le_bytes());
    }
    out
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// An 8-bit greyscale PNG of `rows` (top row first), deflated with stored blocks.
fn png(rows: &[Vec<u8>]) -> Vec<u8> {
    let (h, w) = (rows.len() as u32, rows[0].len() as u32);
    let mut raw = Vec::new();
    for r in rows {
        raw.push(0u8);
        raw.extend(r);
    }
    let mut z = vec![0x78, 0x01];
    for (i, block) in raw.chunks(65_535).enumerate() {
        let last = (i + 1) * 65_535 >= raw.len();
        z.push(last as u8);
        z.extend((block.len() as u16).to_le_bytes());
        z.extend((!(block.len() as u16)).to_le_bytes());
        z.extend(block);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65_521;
        b = (b + a) % 65_521;
    }
    z.extend(((b << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &z);
    chunk(b"IEND", &[]);
    out
}

fn map(file: PathBuf, size_m: [f64; 2], height_m: f64) -> Source {
    Source::Map(HeightMap {
        file,
        size_m,
        height_m,
    })
}

#[test]
fn a_user_npy_height_map_loads_as_seen_from_above() {
    let dir = Scratch::new("npy");
    // 3 rows × 4 columns; the first row (+y edge) highest, 0.3 m.
    let values = [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0];
    let file = dir.file("ramp.npy", &npy(&[3, 4], &values));
    let model = terrain::model(Path::new(MJCF), &map(file, [4.0, 3.0], 1.0)).unwrap();
    let hf = model.hfield_id(MAP_NAME).unwrap();
    // A user's map is not a generated terrain: no episode writes into it.
    assert!(!terrain::is_generated(&model));
    assert_eq!(model.hfield_shape(hf), (3, 4));
    let s = model.hfield_size(hf);
    assert_eq!((s[0], s[1]), (2.0, 1.5));
    // MuJoCo's row 0 is the −y edge: the array's last row.
    for (r, c, want) in [(0, 0, 0.0), (2, 3, 0.3), (1, 3, 0.2), (1, 0, 0.1)] {
        let (x, y) = (-2.0 + c as f64 * 4.0 / 3.0, -1.5 + r as f64 * 1.5);
        let got = stored_height(&model, x, y);
        assert!(
            (got - want).abs() < 1e-6,
            "row {r} column {c}: {got} for {want}"
        );
    }
    // The robot still resolves on it, and its floor collides with nothing.
    let robot = Robot::new(&model).unwrap();
    assert_eq!(model.geom_contype()[robot.floor_geom], 0);
    assert_eq!(model.geom_conaffinity()[robot.floor_geom], 0);
}

#[test]
fn a_user_png_height_map_loads_through_mujoco() {
    let dir = Scratch::new("png");
    // Top row white, bottom row at grey 51 (the darkest), 5 columns.
    let rows = vec![vec![255u8; 5], vec![153; 5], vec![51; 5]];
    let file = dir.file("map.png", &png(&rows));
    let model = terrain::model(Path::new(MJCF), &map(file, [4.0, 4.0], 0.5)).unwrap();
    let hf = model.hfield_id(MAP_NAME).unwrap();
    assert_eq!(model.hfield_shape(hf), (3, 5));
    let top = stored_height(&model, 0.0, 2.0);
    let middle = stored_height(&model, 0.0, 0.0);
    let bottom = stored_height(&model, 0.0, -2.0);
    // MuJoCo puts the image's top row at +y and scales its grey levels from
    // the darkest (0) to the brightest (1).
    assert!((top - 0.5).abs() < 1e-6, "top {top}");
    assert!((middle - 0.25).abs() < 1e-6, "middle {middle}");
    assert!(bottom.abs() < 1e-6, "bottom {bottom}");
}

#[test]
fn a_bad_height_map_gets_a_one_line_error() {
    let dir = Scratch::new("bad");
    let nan = dir.file("nan.npy", &npy(&[2, 2], &[0.0, f32::NAN, 0.0, 0.0]));
    let flat = dir.file("flat.npy", &npy(&[5], &[0.0; 5]));
    let cube = dir.file("cube.npy", &npy(&[2, 2, 2], &[0.0; 8]));
    let thin = dir.file("thin.npy", &npy(&[1, 5], &[0.0; 5]));
    let short = dir.file("short.npy", &npy(&[3, 3], &[0.0; 4]));
    let text = dir.file("map.png", b"just some text, not an image\n");
    let broken = dir.file("broken.png", &png(&vec![vec![0u8; 4]; 4])[..40]);
    let good = dir.file("good.npy", &npy(&[2, 2], &[0.0; 4]));
    let cases: Vec<(Source, &str)> = vec![
        (
            map(dir.0.join("missing.png"), [4.0, 4.0], 0.2),
            "missing.png",
        ),
        (map(dir.0.clone(), [4.0, 4.0], 0.2), "directory"),
        (map(nan, [4.0, 4.0], 1.0), "finite"),
        (map(flat, [4.0, 4.0], 1.0), "2-D"),
        (map(cube, [4.0, 4.0], 1.0), "2-D"),
        (map(thin, [4.0, 4.0], 1.0), "2 x 2"),
        (map(short, [4.0, 4.0], 1.0), "bytes of data"),
        (map(text, [4.0, 4.0], 0.2), "not a PNG or a .npy"),
        (map(broken, [4.0, 4.0], 0.2), "broken.png"),
        (map(good.clone(), [0.0, 4.0], 1.0), "size_m"),
        (map(good.clone(), [4.0, f64::NAN], 1.0), "size_m"),
        (map(good, [4.0, 4.0], -1.0), "height_m"),
    ];
    for (source, says) in cases {
        let e = terrain::model(Path::new(MJCF), &source)
            .err()
            .unwrap_or_else(|| panic!("{source:?} loaded"));
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "{msg:?} spans lines");
        assert!(msg.contains(says), "{msg:?} does not say {says:?}");
    }
}

#[test]
fn bad_ranges_are_refused_in_one_line() {
    let d = Terrain::default();
    let cases = [
        (
            Terrain {
                rough_amplitude_m: [0.1, 0.05],
                ..d
            },
            "rough_amplitude_m",
        ),
        (
            Terrain {
                stair_rise_m: [0.1, f64::NAN],
                ..d
            },
            "stair_rise_m",
        ),
        (
            Terrain {
                stair_steps: [0, 3],
                ..d
            },
            "stair_steps",
        ),
        (
            Terrain {
                stair_steps: [3, 12],
                stair_rise_m: [0.1, 0.3],
                ..d
            },
            "more than",
        ),
        (
            Terrain {
                slope_deg: [0.0, 40.0],
                ..d
            },
            "slope_deg",
        ),
        (
            Terrain {
                stone_count: [5, 2],
                ..d
            },
            "stone_count",
        ),
        (
            Terrain {
                rough_scales: 0,
                ..d
            },
            "rough_scales",
        ),
        (
            Terrain {
                kinds: terrain::KindWeights {
                    rough: 0.0,
                    stones: 0.0,
                    stairs: 0.0,
                    slope: 0.0,
                },
                ..d
            },
            "at least one weight",
        ),
        (
            Terrain {
                kinds: terrain::KindWeights {
                    rough: -1.0,
                    ..d.kinds
                },
                ..d
            },
            "kinds.rough",
        ),
    ];
    for (t, says) in cases {
        let msg = t.validate().unwrap_err();
        assert!(
            !msg.contains('\n') && msg.contains(says),
            "{msg:?} does not say {says:?}"
        );
    }
    let dir = Scratch::new("ranges");
    let unknown = dir.file("t.json", br#"{"stair_rise": [0.1, 0.2]}"#);
    let msg = Terrain::from_file(&unknown).unwrap_err().to_string();
    assert!(
        msg.contains("unknown field") && !msg.contains('\n'),
        "{msg}"
    );
    let partial = dir.file(
        "p.json",
        br#"{"kinds": {"stairs": 0}, "slope_deg": [0, 25]}"#,
    );
    let t = Terrain::from_file(&partial).unwrap();
    assert_eq!(t.kinds.stairs, 0.0);
    assert_eq!(t.kinds.rough, 1.0);
    assert_eq!(t.slope_deg, [0.0, 25.0]);
    let steep = dir.file("s.json", br#"{"slope_deg": [0, 30]}"#);
    assert!(Terrain::from_file(&steep)
        .unwrap_err()
        .to_string()
        .contains("slope_deg"));
}

#[test]
fn the_terrain_task_on_flat_ground_recovers_as_the_randomized_task_does() {
    use shellflip::env::{Env, Task};
    use shellflip::eval::Batch;
    use shellflip::registry::factory;
    let (plain, plain_robot) = load();
    let model = terrain::task_model(Path::new(MJCF), &Task::Terrain.config()).unwrap();
    let robot = Robot::new(&model).unwrap();
    // The terrain task refuses the plain model: it has no ground to write.
    assert!(Env::new(&plain, &plain_robot, Task::Terrain.config()).is_err());
    let flat = Terrain {
        kinds: terrain::KindWeights {
            rough: 0.0,
            stones: 0.0,
            stairs: 0.0,
            slope: 1.0,
        },
        slope_deg: [0.0, 0.0],
        ..Terrain::default()
    };
    let terrain_cfg = shellflip::env::EnvConfig {
        terrain: Some(flat),
        ..Task::Terrain.config()
    };
    // The same falls, bodies, sensing and latency, without the terrain.
    let plane_cfg = shellflip::env::EnvConfig {
        terrain: None,
        ..terrain_cfg
    };
    assert_eq!(terrain_cfg.task(), Task::Terrain);
    assert_eq!(plane_cfg.task(), Task::Randomized);
    let recovered = |model: &Model, robot: &Robot, cfg| {
        let f = factory("bangbang", None, model, robot).unwrap();
        let batch = Batch {
            model,
            robot,
            cfg,
            threads: 2,
            record_poses: false,
        };
        batch
            .run(f.as_ref(), 4, 8, 0)
            .unwrap()
            .iter()
            .map(|t| t.recovered_since())
            .collect::<Vec<_>>()
    };
    let on_terrain = recovered(&model, &robot, terrain_cfg);
    let on_plane = recovered(&plain, &plain_robot, plane_cfg);
    let n = |v: &[Option<f64>]| v.iter().filter(|r| r.is_some()).count();
    assert!(n(&on_plane) >= 7, "{on_plane:?}");
    assert!(
        n(&on_terrain) >= n(&on_plane) - 1,
        "terrain {on_terrain:?}, plane {on_plane:?}"
    );
    // Recovered at nearly the same time: the terrain's flat plane is the floor.
    for (a, b) in on_terrain.iter().zip(&on_plane) {
        if let (Some(a), Some(b)) = (a, b) {
            assert!(
                (a - b).abs() < 1.0,
                "recovered at {a} s on terrain, {b} s on the plane"
            );
        }
    }
}

#[test]
fn eval_runs_the_terrain_task_and_refuses_bad_ranges_in_one_line() {
    let os = std::ffi::OsStr::new;
    let (code, out, err) = shellflip(&[
        os("eval"),
        os(MJCF),
        os("--controller"),
        os("bangbang"),
        os("--task"),
        os("terrain"),
        os("--episodes"),
        os("2"),
        os("--json"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["task"], "terrain");
    assert_eq!(v["episodes"], 2);
    let dir = Scratch::new("cli");
    for (text, says) in [
        (&br#"{"stair_rise": [0.1, 0.2]}"#[..], "unknown field"),
        (&br#"{"slope_deg": [0, 60]}"#[..], "slope_deg"),
    ] {
        let file = dir.file("t.json", text);
        let (code, _, err) = shellflip(&[
            os("eval"),
            os(MJCF),
            os("--controller"),
            os("pid"),
            os("--terrain"),
            file.as_os_str(),
        ]);
        assert_eq!(code, 2);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{err}");
    }
}

#[test]
fn eval_runs_on_a_user_height_map_and_refuses_a_bad_one_in_one_line() {
    let os = std::ffi::OsStr::new;
    let dir = Scratch::new("cli-map");
    // Bumps of ±5 cm, 6 m a side, 31 × 31 heights.
    let n = 31;
    let values: Vec<f32> = (0..n * n)
        .map(|k| {
            let (x, y) = ((k % n) as f32 * 0.2 - 3.0, (k / n) as f32 * 0.2 - 3.0);
            0.05 * (2.0 * x).sin() * (1.5 * y).cos()
        })
        .collect();
    let map = dir.file("bumps.npy", &npy(&[n, n], &values));
    let eval = |extra: &[&std::ffi::OsStr]| {
        let mut args = vec![
            os("eval"),
            os(MJCF),
            os("--controller"),
            os("bangbang"),
            os("--episodes"),
            os("2"),
            os("--threads"),
            os("1"),
            os("--json"),
        ];
        args.extend_from_slice(extra);
        shellflip(&args)
    };
    let (code, out, err) = eval(&[
        os("--terrain"),
        map.as_os_str(),
        os("--terrain-size"),
        os("6"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["task"], "terrain");
    assert_eq!(v["episodes"], 2);
    // One map for every episode: no generated ground, so no rows per kind.
    assert!(v.get("by_terrain").is_none(), "{v}");
    let ranges = dir.file("r.json", b"{}");
    let text = dir.file("bumps.txt", b"1 2 3");
    let broken = dir.file("broken.npy", b"\x93NUMPY garbage");
    for (extra, says) in [
        (vec![os("--terrain"), map.as_os_str()], "--terrain-size"),
        (
            vec![
                os("--terrain"),
                map.as_os_str(),
                os("--terrain-size"),
                os("1"),
            ],
            "--terrain-size must be",
        ),
        (
            vec![
                os("--terrain"),
                broken.as_os_str(),
                os("--terrain-size"),
                os("6"),
            ],
            "broken.npy",
        ),
        (vec![os("--terrain"), text.as_os_str()], "FILE.json"),
        (
            vec![
                os("--terrain"),
                ranges.as_os_str(),
                os("--terrain-size"),
                os("6"),
            ],
            "terrain ranges",
        ),
        (vec![os("--terrain-size"), os("6")], "need a height map"),
    ] {
        let (code, _, err) = eval(&extra);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{extra:?}: {err}");
    }
}

#[test]
fn rows_per_terrain_kind_come_back_from_the_log_alone() {
    let os = std::ffi::OsStr::new;
    let dir = Scratch::new("compare");
    let kinds = dir.file(
        "k.json",
        br#"{"kinds": {"rough": 0, "stones": 1, "stairs": 1, "slope": 1}}"#,
    );
    let log = dir.0.join("swing.mcap");
    let (code, out, err) = shellflip(&[
        os("eval"),
        os(MJCF),
        os("--controller"),
        os("swing"),
        os("--terrain"),
        kinds.as_os_str(),
        os("--episodes"),
        os("6"),
        os("--threads"),
        os("1"),
        os("--json"),
        os("--log"),
        log.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    let row: serde_json::Value = serde_json::from_str(&out).unwrap();
    let by = row["by_terrain"].as_object().unwrap();
    assert!(by.len() >= 2, "{by:?}");
    let episodes: u64 = by.values().map(|r| r["episodes"].as_u64().unwrap()).sum();
    assert_eq!(episodes, 6);
    assert!(!by.contains_key("rough"));
    let (code, out, err) = shellflip(&[os("compare"), log.as_os_str(), os("--json")]);
    assert_eq!(code, 0, "{err}");
    let rows: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(rows["runs"][0]["by_terrain"], row["by_terrain"]);
    assert!(by.values().all(|r| r["task"] == "terrain"));
    // The text table has a line per kind.
    let (_, text, _) = shellflip(&[os("compare"), log.as_os_str()]);
    for kind in by.keys() {
        assert!(text.contains(&format!("  {kind}: %")), "{text}");
    }
}
