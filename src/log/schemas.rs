//! The JSON Schemas embedded in the logs, one per channel.
//!
//! shellflip's own messages (`shellflip.State`, `shellflip.Event`,
//! `shellflip.TrainEpisode`) are defined here. The 3D messages
//! (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`) embed Foxglove's own
//! published JSON Schemas, unchanged: the files in `foxglove-schemas/` are
//! exported from the npm package `@foxglove/schemas` (pinned in
//! `scripts/foxglove/package.json`) by `scripts/foxglove/export-schemas.js`,
//! and a test checks they still equal the package's. Foxglove recognises a JSON
//! channel by its schema name.
//!
//! Every schema is one that Foxglove's loader (`parseJsonSchema`) accepts: an
//! object root with `properties`, each field of a single `type` (no type
//! arrays, no `null`, no `oneOf` but its integer enums), every nested object
//! with its own `properties` (`docs/foxglove.md`, "Schemas"). Numbers a
//! simulation can make non-finite (observations, action, reward, losses) are
//! declared `number`, marked `"nullable": true`, and written as `null` when
//! non-finite (JSON has no NaN); readers turn `null` back into NaN.

use super::format::Schema;
use crate::env::terrain::Kind;
use serde_json::{json, Value};

/// The per-step fields of `/{c}/state` besides `t` and `episode`, in message order.
pub const STATE_NUMBERS: [&str; 12] = [
    "x",
    "x_dot",
    "theta",
    "theta_dot",
    "phi",
    "phi_unwrapped",
    "phi_dot",
    "contact_force",
    "action",
    "reward",
    "actuator_energy",
    "peak_hip_torque",
];

/// The text of `schema`.
pub fn text(schema: Schema) -> String {
    match schema {
        Schema::State => state().to_string(),
        Schema::Event => event().to_string(),
        Schema::TrainEpisode => train_episode().to_string(),
        Schema::FrameTransforms => FOXGLOVE_FRAME_TRANSFORMS.to_string(),
        Schema::SceneUpdate => FOXGLOVE_SCENE_UPDATE.to_string(),
    }
}

/// Foxglove's JSON Schema of `foxglove.FrameTransforms`, from `@foxglove/schemas`.
const FOXGLOVE_FRAME_TRANSFORMS: &str = include_str!("foxglove-schemas/FrameTransforms.json");
/// Foxglove's JSON Schema of `foxglove.SceneUpdate`, from `@foxglove/schemas`.
const FOXGLOVE_SCENE_UPDATE: &str = include_str!("foxglove-schemas/SceneUpdate.json");

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

/// A number that is written as `null` when it is not finite. `nullable`
/// says so to validators that know the keyword (others, and Foxglove, ignore it).
fn nullable(description: &str) -> Value {
    json!({
        "type": "number",
        "nullable": true,
        "description": format!("{description}; null when not finite"),
    })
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
        "Roll made continuous through ±π within the episode, for plotting: the first sample's phi, then its changes (rad)",
        "Roll rate (rad/s)",
        "Shell–ground normal contact force (N)",
        "Action in [-1, 1] (×40 N)",
        "Reward received for the action",
        "Actuator energy spent during the step, integral of sum |torque x joint speed| dt (J)",
        "Largest |hip torque| during the step (N m)",
    ];
    for (name, d) in STATE_NUMBERS.iter().zip(described) {
        props.insert((*name).into(), nullable(d));
    }
    props.insert("episode".into(), integer("Episode index in its batch"));
    let mut schema = object(
        Schema::State.name(),
        "One control step of an episode (null: a non-finite value)",
        Value::Object(props),
    );
    // Written in the joints action mode only, so not required.
    schema["properties"]["joints"] = json!({
        "type": "array",
        "items": {"type": "number"},
        "description": "The joints action mode's eight servo targets in [-1, 1]: hips fl, fr, hl, hr, then knees fl, fr, hl, hr (absent in the 1-D mode)",
    });
    schema
}

/// The kinds of `/{c}/event`, in the order an episode can have them.
pub const EVENT_KINDS: [&str; 6] = [
    "episode_start",
    "push_start",
    "push_end",
    "recovered",
    "truncated",
    "unstable",
];

/// One object for every kind: `t`, `episode` and `kind` always, the other
/// fields only with the kinds their descriptions name.
fn event() -> Value {
    let push = object(
        "shellflip.Push",
        "episode_start: the planned lateral force on the shell along world +y (absent: no push)",
        json!({
            "force_n": number("Force (N)"),
            "start_s": number("Start (s)"),
            "duration_s": number("Duration (s)"),
        }),
    );
    json!({
        "title": Schema::Event.name(),
        "description": "Something that happened in an episode; each episode starts with episode_start and ends with one of recovered, truncated, unstable",
        "type": "object",
        "properties": {
            "t": number("Sim time within the episode (s)"),
            "episode": integer("Episode index in its batch"),
            "kind": {
                "type": "string",
                "enum": EVENT_KINDS,
                "description": "What happened",
            },
            "seed": {
                "type": "string",
                "pattern": "^[0-9]+$",
                "description": "episode_start: seed of the episode's reset, a u64 in decimal (a string, so JavaScript reads it exactly)",
            },
            "push": push,
            "ground": {
                "type": "object",
                "description": "episode_start on the terrain task: the episode's ground, its kind and the parameters it was drawn with (docs/task.md, The terrain task)",
                "properties": {
                    "kind": {
                        "type": "string",
                        "enum": Kind::ALL.map(Kind::name),
                        "description": "rough, stones, stairs or slope",
                    },
                },
                "required": ["kind"],
            },
            "force_n": number("push_start: force (N)"),
            "since": number("recovered: start of the recovered hold window (s)"),
            "detail": {"type": "string", "description": "unstable: MuJoCo's warnings"},
        },
        "required": ["t", "episode", "kind"],
        // Validators also check each kind's own fields (Foxglove reads only
        // `type` and `properties`, and ignores this).
        "allOf": [
            kind_requires("episode_start", &["seed"]),
            kind_requires("push_start", &["force_n"]),
            kind_requires("recovered", &["since"]),
            kind_requires("unstable", &["detail"]),
        ],
    })
}

/// "An event of `kind` has the fields `fields`", as a JSON Schema condition.
fn kind_requires(kind: &str, fields: &[&str]) -> Value {
    json!({
        "if": {"properties": {"kind": {"const": kind}}, "required": ["kind"]},
        "then": {"required": fields},
    })
}

fn train_episode() -> Value {
    object(
        Schema::TrainEpisode.name(),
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
