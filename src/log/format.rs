//! The MCAP format of shellflip's logs in one place (`docs/foxglove.md`): the
//! topics, the schema names, the encodings, the metadata records and their
//! keys, the attachment and the log-time slots — what [`super::writer`]
//! writes and [`super::reader`] reads back —, and the record iterator both
//! read files with.

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The schemas, one per kind of channel ([`super::schemas`] holds their
/// texts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schema {
    /// `/{c}/state`: one message per control step.
    State,
    /// `/{c}/event`: an episode's start, its events and its end.
    Event,
    /// `/train/episode`: one message per training episode.
    TrainEpisode,
    /// `/{c}/tf`: the bodies' poses (Foxglove's own schema).
    FrameTransforms,
    /// `/{c}/scene`: the robot's shapes (Foxglove's own schema).
    SceneUpdate,
}

impl Schema {
    /// Its name in the file: Foxglove recognises a JSON channel by it.
    pub fn name(self) -> &'static str {
        match self {
            Schema::State => "shellflip.State",
            Schema::Event => "shellflip.Event",
            Schema::TrainEpisode => "shellflip.TrainEpisode",
            Schema::FrameTransforms => "foxglove.FrameTransforms",
            Schema::SceneUpdate => "foxglove.SceneUpdate",
        }
    }
}

/// The topics: each controller's under its name, so that logs of several
/// controllers open together without collisions.
pub mod topic {
    /// `controller`'s per-step states.
    pub fn state(controller: &str) -> String {
        format!("/{controller}/state")
    }

    /// `controller`'s episode events.
    pub fn event(controller: &str) -> String {
        format!("/{controller}/event")
    }

    /// `controller`'s body poses.
    pub fn tf(controller: &str) -> String {
        format!("/{controller}/tf")
    }

    /// `controller`'s robot shapes.
    pub fn scene(controller: &str) -> String {
        format!("/{controller}/scene")
    }

    /// The training curve.
    pub const TRAIN: &str = "/train/episode";
}

/// Encoding of every message.
pub const MESSAGE_ENCODING: &str = "json";
/// Encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// The metadata records and their keys (every value a string).
pub mod meta {
    /// The record describing the run, first in the file, and its keys.
    pub mod run {
        /// The record's name.
        pub const NAME: &str = "shellflip";
        /// The controller's name, the topics' prefix.
        pub const CONTROLLER: &str = "controller";
        /// The batch's or the run's seed.
        pub const SEED: &str = "seed";
        /// The shell's edge angle (rad).
        pub const EDGE_ANGLE: &str = "edge_angle";
        /// Every parameter of the run, as JSON.
        pub const PARAMETERS: &str = "parameters";
        /// SHA-256 of the MJCF attached.
        pub const MODEL_SHA256: &str = "model_sha256";
        /// The program's version.
        pub const PROGRAM_VERSION: &str = "program_version";
        /// MuJoCo's version.
        pub const MUJOCO_VERSION: &str = "mujoco_version";
    }

    /// The record closing an eval file, and its keys.
    pub mod summary {
        /// The record's name.
        pub const NAME: &str = "shellflip.summary";
        /// The paper's push tolerance (N), `null` when not searched.
        pub const PUSH_TOLERANCE_N: &str = "push_tolerance_n";
        /// The worst-case tolerance (JSON, as in `eval`'s JSON), when searched.
        pub const WORST_TOLERANCE: &str = "worst_tolerance";
    }
}

/// The one attachment: the MJCF file the run simulated.
pub mod attachment {
    /// Its name.
    pub const NAME: &str = "robot.xml";
    /// Its media type.
    pub const MEDIA_TYPE: &str = "application/xml";
}

/// Each rollout occupies a slot of this much log time (or a multiple, if
/// longer), so episode `k` of every file starts at `k × 20 s`.
pub const SLOT_S: f64 = 20.0;
/// [`SLOT_S`] in nanoseconds of log time.
pub const SLOT_NS: u64 = SLOT_S as u64 * 1_000_000_000;

/// Largest record (or decompressed chunk) the reader accepts: far above what
/// the writer makes, so a corrupt size field cannot make it allocate gigabytes.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// The records of an MCAP file in file order, chunks unpacked, end magic not
/// required, each record and chunk at most [`MAX_RECORD_BYTES`].
pub struct Records<'a> {
    buf: &'a [u8],
    reader: LinearReader,
}

/// [`Records`] of `bytes`.
pub fn records(bytes: &[u8]) -> Records<'_> {
    Records {
        buf: bytes,
        reader: LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_end_magic(true)
                .with_record_length_limit(MAX_RECORD_BYTES),
        ),
    }
}

impl Iterator for Records<'_> {
    type Item = mcap::McapResult<Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let len = need.min(self.buf.len());
                    self.reader.insert(len).copy_from_slice(&self.buf[..len]);
                    self.reader.notify_read(len);
                    self.buf = &self.buf[len..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(|r| r.into_owned()))
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}
