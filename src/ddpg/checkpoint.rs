//! The checkpoint: the whole training state in one verified file, for exact resume.

use super::agent::{policy_prefix, Agent, Scalars};
use super::hyper::Hyper;
use super::layout::{Dims, Role};
use super::net::Net;
use super::policy::Policy;
use super::tensors::Tensors;
use crate::error::{Context, Error, ErrorKind, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;
use tch::Tensor;

impl Agent {
    /// Writes the whole training state to `path` atomically (temporary file,
    /// then rename); `extra` is stored alongside (the caller's history).
    pub fn save(&self, path: &Path, extra: &serde_json::Value) -> Result<()> {
        let mut tensors = Tensors::new();
        let state = self.save_into(&mut tensors)?;
        let header = Header {
            state,
            tensors: tensors.names(),
            extra: extra.clone(),
        };
        Checkpoint::write(path, &header, tensors.data_in_order())
    }

    /// Restores an agent saved by [`Agent::save`]; returns it and the `extra`.
    /// `hyper` (from the run's config.json) must match the checkpoint's.
    pub fn load(path: &Path, hyper: &Hyper) -> Result<(Agent, serde_json::Value)> {
        let ck = Checkpoint::read(path)?;
        let what = || format!("checkpoint {}", path.display());
        if *hyper != ck.header.state.hyper {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                    "{}: its hyperparameters differ from the run's config.json",
                    what()
                ),
            ));
        }
        hyper.validate()?;
        let agent = Agent::load_from(&ck.tensors, ck.header.state).context(what())?;
        Ok((agent, ck.header.extra))
    }

    /// A new agent warm-started from the checkpoint at `path`, another run's
    /// ([`Agent::warm_start`]: its policy as actor and target actor — the
    /// best validated actor if it kept one, else its last —, its critics and
    /// their targets; fresh optimizers, empty replay). The learner `hyper`
    /// may differ from the source's in anything but the networks: their
    /// sizes `dims` (the action mode's), hidden widths and number of critics
    /// must be the checkpoint's, or it is refused
    /// ([`ErrorKind::CheckpointMismatch`]). The file is only read.
    pub fn init_from(
        path: &Path,
        hyper: Hyper,
        dims: Dims,
        seed: u64,
    ) -> Result<(Agent, WarmSource)> {
        let bytes = Checkpoint::bytes(path)?;
        let ck = Checkpoint::parse(path, &bytes)?;
        let theirs = &ck.header.state;
        let shape = |h: &Hyper, d: Dims| {
            let widths = |w: &[usize]| w.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
            let critics = if h.twin_critics {
                "twin critics"
            } else {
                "critic"
            };
            format!(
                "actor {}, {critics} {}, features {}, actions {}",
                widths(&h.actor_hidden),
                widths(&h.critic_hidden),
                d.features,
                d.actions
            )
        };
        let (mine, source) = (shape(&hyper, dims), shape(&theirs.hyper, theirs.dims));
        if mine != source {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                    "checkpoint {}: its networks ({source}) are not this run's ({mine}); a warm start needs the same sizes and action mode",
                    path.display()
                ),
            ));
        }
        let actor = policy_prefix(&ck.tensors);
        let agent = Agent::warm_start(hyper, dims, seed, &ck.tensors, actor)
            .context(format!("checkpoint {}", path.display()))?;
        let source = WarmSource {
            checkpoint_sha256: Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
            env_steps: theirs.counters.env_steps,
            actor: actor.to_string(),
        };
        Ok((agent, source))
    }
}

/// The checkpoint a warm start began from ([`Agent::init_from`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmSource {
    /// SHA-256 of the whole checkpoint file (as `sha256sum` prints it).
    pub checkpoint_sha256: String,
    /// Env steps the source run had trained when it was written.
    pub env_steps: u64,
    /// The source's actor taken: `best_actor` (its best validated one) or
    /// `actor` (its last, when it validated none).
    pub actor: String,
}

impl Policy {
    /// [`Policy::load`], refusing a checkpoint whose hyperparameters are not
    /// `hyper`, its run's `config.json`.
    pub fn load_for(path: &Path, hyper: &Hyper) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        if *hyper != ck.header.state.hyper {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                "checkpoint {}: its network or hyperparameters differ from the run's config.json",
                path.display()
            ),
            ));
        }
        let actor = ck.policy_actor(path)?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }

    /// The run's policy from the checkpoint at `path`: the best validated
    /// actor if the run evaluated one, else the current actor.
    pub fn load(path: &Path) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        let hyper = &ck.header.state.hyper;
        let actor = ck.policy_actor(path)?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }
}

/// The JSON header of a checkpoint: everything that is not a tensor.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Header {
    /// The agent's scalars (its fields are the header's first ones).
    #[serde(flatten)]
    state: Scalars,
    /// Name and shape of each tensor, in the order of the data that follows.
    tensors: Vec<(String, Vec<i64>)>,
    extra: serde_json::Value,
}

/// First bytes of every checkpoint file.
const MAGIC: &[u8] = b"shellflip-ddpg-checkpoint-v1\n";

/// A checkpoint file read and verified: `MAGIC`, header length (u64 LE), the
/// JSON header, the tensors' `f32` LE data, then the SHA-256 of everything before.
struct Checkpoint {
    header: Header,
    /// The tensors the header lists, with their numbers.
    tensors: Tensors,
}

impl Checkpoint {
    fn write<'a>(
        path: &Path,
        header: &Header,
        data: impl Iterator<Item = &'a [f32]>,
    ) -> Result<()> {
        let head = serde_json::to_vec(header)?;
        let mut bytes = Vec::with_capacity(MAGIC.len() + 8 + head.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(head.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&head);
        for d in data {
            bytes.reserve(4 * d.len());
            for x in d {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        let sum = Sha256::digest(&bytes);
        bytes.extend_from_slice(&sum);
        let tmp = path.with_extension("tmp");
        let write = || -> std::io::Result<()> {
            let mut f = crate::files::create_fresh(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        };
        write()
            .inspect_err(|_| {
                let _ = std::fs::remove_file(&tmp);
            })
            .context(format!("writing checkpoint {}", path.display()))
    }

    fn read(path: &Path) -> Result<Checkpoint> {
        Checkpoint::parse(path, &Checkpoint::bytes(path)?)
    }

    /// The bytes of the checkpoint file at `path` (bounded in size).
    fn bytes(path: &Path) -> Result<Vec<u8>> {
        crate::files::read_limited(
            path,
            "checkpoint",
            crate::files::MAX_CHECKPOINT_BYTES,
            Some(MAGIC),
        )
    }

    /// The checkpoint read from `path` as `bytes`, verified.
    fn parse(path: &Path, bytes: &[u8]) -> Result<Checkpoint> {
        let what = || format!("checkpoint {}", path.display());
        let corrupt = |why: &str| {
            Error::of_kind(
                ErrorKind::CorruptCheckpoint,
                format!("{}: corrupt ({why})", what()),
            )
        };
        if bytes.len() < MAGIC.len() + 8 + 32 || !bytes.starts_with(MAGIC) {
            return Err(corrupt("not a shellflip checkpoint"));
        }
        let (body, sum) = bytes.split_at(bytes.len() - 32);
        if Sha256::digest(body).as_slice() != sum {
            return Err(corrupt("checksum mismatch"));
        }
        let mut len = [0u8; 8];
        len.copy_from_slice(&body[MAGIC.len()..MAGIC.len() + 8]);
        let start = MAGIC.len() + 8;
        let end = usize::try_from(u64::from_le_bytes(len))
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= body.len())
            .ok_or_else(|| corrupt("bad header length"))?;
        let header: Header =
            serde_json::from_slice(&body[start..end]).map_err(|_| corrupt("bad header"))?;
        let mut data = Vec::with_capacity(header.tensors.len());
        let mut at = end;
        for (_, shape) in &header.tensors {
            let n = shape
                .iter()
                .try_fold(1usize, |acc, &d| {
                    usize::try_from(d).ok().and_then(|d| acc.checked_mul(d))
                })
                .ok_or_else(|| corrupt("bad shape"))?;
            let stop = n
                .checked_mul(4)
                .and_then(|b| at.checked_add(b))
                .filter(|&s| s <= body.len());
            let stop = stop.ok_or_else(|| corrupt("truncated"))?;
            data.push(
                body[at..stop]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            );
            at = stop;
        }
        if at != body.len() {
            return Err(corrupt("trailing bytes"));
        }
        let tensors = Tensors::from_parts(header.tensors.clone(), data);
        Ok(Checkpoint { header, tensors })
    }

    /// The run's policy (see [`policy_prefix`]) as a network of the
    /// checkpoint's sizes and hidden widths.
    fn policy_actor(&self, path: &Path) -> Result<Net> {
        let state = &self.header.state;
        Net::load_from(
            &self.tensors,
            policy_prefix(&self.tensors),
            Role::Actor,
            state.dims,
            &state.hyper.actor_hidden,
        )
        .context(format!("checkpoint {}", path.display()))
    }
}

/// The policy of the checkpoint at `path` (see [`Policy::load`]) as named
/// tensors plus `bn.eps`, for `export`.
pub fn actor_tensors(path: &Path) -> Result<Vec<(String, Tensor)>> {
    let ck = Checkpoint::read(path)?;
    let hyper = &ck.header.state.hyper;
    let actor = ck.policy_actor(path)?;
    let mut out = actor.named();
    out.push(("bn.eps".into(), Tensor::from_slice(&[hyper.bn_eps as f32])));
    Ok(out)
}
