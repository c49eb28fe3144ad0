//! The JSON Schemas embedded in the logs, one per channel.
//!
//! shellflip's own messages (`shellflip.State`, `shellflip.Event`,
//! `shellflip.TrainEpisode`) are defined here. The 3D messages use Foxglove's
//! schema names (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`) and
//! describe, field for field, the part of Foxglove's published definitions
//! this program writes: Foxglove recognises a JSON channel by its schema name,
//! and any reader can validate the messages against the embedded text.
//!
//! Numbers a simulation can make non-finite (observations, action, reward,
//! losses) are `["number", "null"]`: JSON has no NaN, so a non-finite value is
//! written as `null` and read back as NaN.

use serde_json::{json, Value};

/// Schema name of `/{c}/state`.
pub const STATE: &str = "shellflip.State";
/// Schema name of `/{c}/event`.
pub const EVENT: &str = "shellflip.Event";
/// Schema name of `/train/episode`.
pub const TRAIN_EPISODE: &str = "shellflip.TrainEpisode";
/// Schema name of `/{c}/tf`.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of `/{c}/scene`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// The per-step fields of `/{c}/state` besides `t` and `episode`, in message order.
pub const STATE_NUMBERS: [&str; 9] = [
    "x",
    "x_dot",
    "theta",
    "theta_dot",
    "phi",
    "phi_dot",
    "contact_force",
    "action",
    "reward",
];

/// The schema text of `name` (one of the constants above).
pub fn text(name: &str) -> Option<String> {
    let schema = match name {
        STATE => state(),
        EVENT => event(),
        TRAIN_EPISODE => train_episode(),
        FRAME_TRANSFORMS => frame_transforms(),
        SCENE_UPDATE => scene_update(),
        _ => return None,
    };
    Some(schema.to_string())
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn nullable(description: &str) -> Value {
    json!({"type": ["number", "null"], "description": description})
}

fn integer(description: &str) -> Value {
    json!({"type": "integer", "minimum": 0, "description": description})
}

fn object(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map_or_else(Vec::new, |p| p.keys().cloned().collect());
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn state() -> Value {
    let mut props = serde_json::Map::new();
    props.insert(
        "t".into(),
        number("Sim time of the observation within its episode (s)"),
    );
    let described = [
        "Foot position: mean lateral offset of the feet from their hips, body frame (m)",
        "Foot speed (m/s)",
        "Leg swing angle: mean hip angle (rad)",
        "Leg swing rate (rad/s)",
        "Roll about the long axis: 0 resting inverted, ±π upright (rad)",
        "Roll rate (rad/s)",
        "Shell–ground normal contact force (N)",
        "Action in [-1, 1] (×40 N)",
        "Reward received for the action",
    ];
    for (name, d) in STATE_NUMBERS.iter().zip(described) {
        props.insert((*name).into(), nullable(d));
    }
    props.insert("episode".into(), integer("Episode index in its batch"));
    object(
        STATE,
        "One control step of an episode (null: a non-finite value)",
        Value::Object(props),
    )
}

fn event() -> Value {
    let variant = |kind: &str, description: &str, extra: Value| {
        let mut props = json!({
            "t": number("Sim time within the episode (s)"),
            "episode": integer("Episode index in its batch"),
            "kind": {"const": kind},
        });
        if let (Some(p), Some(e)) = (props.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        object(kind, description, props)
    };
    let push = object(
        "shellflip.Push",
        "A lateral force on the shell along world +y",
        json!({
            "force_n": number("Force (N)"),
            "start_s": number("Start (s)"),
            "duration_s": number("Duration (s)"),
        }),
    );
    json!({
        "title": EVENT,
        "description": "Something that happened in an episode; each episode starts with episode_start and ends with one of recovered, truncated, unstable",
        "oneOf": [
            variant("episode_start", "The episode began", json!({
                "seed": integer("Seed of the episode's reset"),
                "push": {"oneOf": [{"type": "null"}, push]},
            })),
            variant("push_start", "The push began", json!({"force_n": number("Force (N)")})),
            variant("push_end", "The push ended", json!({})),
            variant("recovered", "The episode ended recovered", json!({
                "since": number("Start of the recovered hold window (s)"),
            })),
            variant("truncated", "The time limit ended the episode", json!({})),
            variant("unstable", "Unstable physics ended the episode", json!({
                "detail": {"type": "string", "description": "MuJoCo's warnings"},
            })),
        ],
    })
}

fn train_episode() -> Value {
    object(
        TRAIN_EPISODE,
        "One finished DDPG training episode",
        json!({
            "episode": integer("Training episode index"),
            "env_steps": integer("Environment steps taken so far in the run"),
            "return": nullable("Undiscounted return of the episode"),
            "length": integer("Control steps in the episode"),
            "recovered": {"type": "boolean", "description": "The episode ended recovered"},
            "critic_loss": nullable("Mean critic loss over the episode's updates (null before learning)"),
            "actor_loss": nullable("Mean actor loss over the episode's updates (null before learning)"),
            "steps_per_s": nullable("Environment steps per second, learning included"),
        }),
    )
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    })
}

fn vector3(description: &str) -> Value {
    object(
        "foxglove.Vector3",
        description,
        json!({"x": number("x"), "y": number("y"), "z": number("z")}),
    )
}

fn quaternion(description: &str) -> Value {
    object(
        "foxglove.Quaternion",
        description,
        json!({"x": number("x"), "y": number("y"), "z": number("z"), "w": number("w")}),
    )
}

fn pose(description: &str) -> Value {
    object(
        "foxglove.Pose",
        description,
        json!({
            "position": vector3("Position"),
            "orientation": quaternion("Orientation"),
        }),
    )
}

fn color(description: &str) -> Value {
    object(
        "foxglove.Color",
        description,
        json!({"r": number("Red, 0 to 1"), "g": number("Green, 0 to 1"), "b": number("Blue, 0 to 1"), "a": number("Alpha, 0 to 1")}),
    )
}

fn array(items: Value, description: &str) -> Value {
    json!({"type": "array", "items": items, "description": description})
}

fn frame_transforms() -> Value {
    let transform = object(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        json!({
            "timestamp": time("Timestamp of the transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": vector3("Translation from parent to child"),
            "rotation": quaternion("Rotation from parent to child"),
        }),
    );
    object(
        FRAME_TRANSFORMS,
        "An array of FrameTransform messages",
        json!({"transforms": array(transform, "Array of transforms")}),
    )
}

fn scene_update() -> Value {
    let cube = object(
        "foxglove.CubePrimitive",
        "A cube or rectangular prism",
        json!({"pose": pose("Centre and orientation"), "size": vector3("Size along each axis"), "color": color("Colour")}),
    );
    let sphere = object(
        "foxglove.SpherePrimitive",
        "A sphere or ellipsoid",
        json!({"pose": pose("Centre and orientation"), "size": vector3("Size (diameter) along each axis"), "color": color("Colour")}),
    );
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        "A cylinder, cone or truncated cone along z",
        json!({
            "pose": pose("Centre and orientation"),
            "size": vector3("Size of the bounding box"),
            "bottom_scale": number("0-1, ratio of the bottom diameter to size.x/size.y"),
            "top_scale": number("0-1, ratio of the top diameter to size.x/size.y"),
            "color": color("Colour"),
        }),
    );
    let point = object(
        "foxglove.Point3",
        "A point",
        json!({"x": number("x"), "y": number("y"), "z": number("z")}),
    );
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        "A set of triangles",
        json!({
            "pose": pose("Origin of the triangles"),
            "points": array(point, "Vertices"),
            "color": color("Solid colour of the whole shape"),
            "colors": array(color("Vertex colour"), "Per-vertex colours (empty: use color)"),
            "indices": array(json!({"type": "integer", "minimum": 0}), "Three indices into points per triangle"),
        }),
    );
    let unused = |what: &str| {
        array(
            json!({"type": "object"}),
            &format!("{what} primitives (none written)"),
        )
    };
    let entity = object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene, made of primitives sharing its frame",
        json!({
            "timestamp": time("Timestamp of the entity"),
            "frame_id": {"type": "string", "description": "Frame of reference"},
            "id": {"type": "string", "description": "Identifier of the entity"},
            "lifetime": {
                "type": "object",
                "title": "duration",
                "description": "Time until removal; zero keeps it until replaced",
                "properties": {
                    "sec": {"type": "integer"},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
                },
                "required": ["sec", "nsec"],
            },
            "frame_locked": {"type": "boolean", "description": "Follow frame_id as it moves"},
            "metadata": array(
                object("foxglove.KeyValuePair", "A key with its value", json!({
                    "key": {"type": "string", "description": "Key"},
                    "value": {"type": "string", "description": "Value"},
                })),
                "Additional metadata",
            ),
            "arrows": unused("Arrow"),
            "cubes": array(cube, "Cube primitives"),
            "spheres": array(sphere, "Sphere primitives"),
            "cylinders": array(cylinder, "Cylinder primitives"),
            "lines": unused("Line"),
            "triangles": array(triangles, "Triangle list primitives"),
            "texts": unused("Text"),
            "models": unused("Model"),
        }),
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        json!({
            "timestamp": time("Only matching entities earlier than this are deleted"),
            "type": {"type": "integer", "enum": [0, 1], "description": "0: matching id, 1: all"},
            "id": {"type": "string", "description": "Identifier to match"},
        }),
    );
    object(
        SCENE_UPDATE,
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": array(deletion, "Scene entities to delete"),
            "entities": array(entity, "Scene entities to add or replace"),
        }),
    )
}
