//! The checkpoint: the whole training state in one verified file, for exact resume.

use super::adam::Adam;
use super::agent::{Agent, Counters, SecondCritic};
use super::features::FEAT_DIM;
use super::hyper::Hyper;
use super::layout::{Layout, Role, STATS};
use super::net::Net;
use super::noise::OuNoise;
use super::policy::Policy;
use super::replay::{Minibatch, Replay};
use crate::error::{Context, Error, ErrorKind, Result};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::Path;
use tch::{Kind, Tensor};

impl Agent {
    /// Writes the whole training state to `path` atomically (temporary file,
    /// then rename); `extra` is stored alongside (the caller's history).
    pub fn save(&self, path: &Path, extra: &serde_json::Value) -> Result<()> {
        let mut tensors: Vec<(String, Vec<i64>, Vec<f32>)> = Vec::new();
        let mut net = |prefix: &str, net: &Net| -> Result<()> {
            for (name, t) in net.named() {
                tensors.push((format!("{prefix}.{name}"), t.size(), to_vec(&t)?));
            }
            Ok(())
        };
        net("actor", &self.actor)?;
        net("critic", &self.critic)?;
        net("target_actor", &self.target_actor)?;
        net("target_critic", &self.target_critic)?;
        if let Some(c2) = &self.critic2 {
            net("critic2", &c2.net)?;
            net("target_critic2", &c2.target)?;
        }
        if let Some(best) = &self.best {
            net("best_actor", best)?;
        }
        let mut opts = vec![
            ("actor_adam", &self.actor_opt),
            ("critic_adam", &self.critic_opt),
        ];
        if let Some(c2) = &self.critic2 {
            opts.push(("critic2_adam", &c2.opt));
        }
        for (prefix, opt) in opts {
            tensors.push((format!("{prefix}.m"), opt.m.size(), to_vec(&opt.m)?));
            tensors.push((format!("{prefix}.v"), opt.v.size(), to_vec(&opt.v)?));
        }
        let rp = &self.replay;
        let (n, d) = (rp.len as i64, FEAT_DIM as i64);
        let rows = |v: &[f32], w: usize| v[..rp.len * w].to_vec();
        tensors.push(("replay.obs".into(), vec![n, d], rows(&rp.obs, FEAT_DIM)));
        tensors.push(("replay.act".into(), vec![n], rows(&rp.act, 1)));
        tensors.push(("replay.rew".into(), vec![n], rows(&rp.rew, 1)));
        tensors.push((
            "replay.next_obs".into(),
            vec![n, d],
            rows(&rp.next_obs, FEAT_DIM),
        ));
        tensors.push(("replay.done".into(), vec![n], rows(&rp.done, 1)));
        if self.hyper.n_step > 1 {
            // With one-step returns every discount is γ: not stored.
            tensors.push(("replay.discount".into(), vec![n], rows(&rp.discount, 1)));
        }
        let header = Header {
            hyper: self.hyper.clone(),
            counters: self.counters,
            rng: self.rng.clone(),
            noise: self.noise,
            actor_adam_t: self.actor_opt.t,
            critic_adam_t: self.critic_opt.t,
            critic2_adam_t: self.critic2.as_ref().map(|c2| c2.opt.t),
            replay_next: rp.next,
            tensors: tensors
                .iter()
                .map(|(n, s, _)| (n.clone(), s.clone()))
                .collect(),
            extra: extra.clone(),
        };
        Checkpoint::write(path, &header, tensors.iter().map(|(_, _, v)| v.as_slice()))
    }

    /// Restores an agent saved by [`Agent::save`]; returns it and the `extra`.
    /// `hyper` (from the run's config.json) must match the checkpoint's.
    pub fn load(path: &Path, hyper: &Hyper) -> Result<(Agent, serde_json::Value)> {
        let ck = Checkpoint::read(path)?;
        let what = || format!("checkpoint {}", path.display());
        if *hyper != ck.header.hyper {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                    "{}: its hyperparameters differ from the run's config.json",
                    what()
                ),
            ));
        }
        // Every network and optimizer comes from the checkpoint's numbers;
        // nothing is drawn at random first.
        hyper.validate()?;
        let net = |prefix: &str, role: Role| {
            let hidden = match role {
                Role::Actor => &hyper.actor_hidden,
                Role::Critic => &hyper.critic_hidden,
            };
            ck.net(prefix, role, hidden).context(what())
        };
        let adam = |prefix: &str, net: &Net, lr: f64, t: i64| -> Result<Adam> {
            let mut opt = Adam::new(net, lr);
            let shape = opt.m.size();
            opt.m = ck.tensor(&format!("{prefix}.m"), &shape).context(what())?;
            opt.v = ck.tensor(&format!("{prefix}.v"), &shape).context(what())?;
            opt.t = t;
            Ok(opt)
        };
        let actor = net("actor", Role::Actor)?;
        let critic = net("critic", Role::Critic)?;
        let critic2 = if hyper.twin_critics {
            let c2 = net("critic2", Role::Critic)?;
            let t = ck.header.critic2_adam_t.ok_or_else(|| {
                Error::of_kind(
                    ErrorKind::CorruptCheckpoint,
                    format!("{}: corrupt (no Adam step count of critic2)", what()),
                )
            })?;
            Some(SecondCritic {
                target: net("target_critic2", Role::Critic)?.detached_copy(),
                opt: adam("critic2_adam", &c2, hyper.critic_lr, t)?,
                net: c2,
            })
        } else {
            None
        };
        let best = if ck.index("best_actor.l0.weight").is_ok() {
            Some(net("best_actor", Role::Actor)?.detached_copy())
        } else {
            None
        };
        let mut agent = Agent {
            hyper: hyper.clone(),
            target_actor: net("target_actor", Role::Actor)?.detached_copy(),
            target_critic: net("target_critic", Role::Critic)?.detached_copy(),
            actor_opt: adam("actor_adam", &actor, hyper.actor_lr, ck.header.actor_adam_t)?,
            critic_opt: adam(
                "critic_adam",
                &critic,
                hyper.critic_lr,
                ck.header.critic_adam_t,
            )?,
            critic2,
            replay: Replay::new(hyper.buffer_size),
            rng: ck.header.rng.clone(),
            noise: ck.header.noise,
            policy: Policy::from_actor(&actor, hyper.bn_eps)?,
            batch: Minibatch::new(hyper.batch_size),
            best,
            counters: ck.header.counters,
            actor,
            critic,
        };
        let n = ck
            .shape("replay.act")
            .context(what())?
            .first()
            .copied()
            .unwrap_or(-1);
        if n < 0 || n as usize > hyper.buffer_size || ck.header.replay_next >= hyper.buffer_size {
            return Err(Error::of_kind(
                ErrorKind::CorruptCheckpoint,
                format!("{}: replay buffer does not fit --buffer-size", what()),
            ));
        }
        let rp = &mut agent.replay;
        rp.len = n as usize;
        rp.next = ck.header.replay_next;
        let d = FEAT_DIM as i64;
        let fill = |name: &str, shape: &[i64], dst: &mut Vec<f32>| -> Result<()> {
            let src = ck.data(name, shape).context(what())?;
            dst[..src.len()].copy_from_slice(src);
            Ok(())
        };
        fill("replay.obs", &[n, d], &mut rp.obs)?;
        fill("replay.act", &[n], &mut rp.act)?;
        fill("replay.rew", &[n], &mut rp.rew)?;
        fill("replay.next_obs", &[n, d], &mut rp.next_obs)?;
        fill("replay.done", &[n], &mut rp.done)?;
        if hyper.n_step > 1 {
            fill("replay.discount", &[n], &mut rp.discount)?;
        } else {
            rp.discount.fill(hyper.gamma as f32);
        }
        Ok((agent, ck.header.extra))
    }
}

impl Policy {
    /// [`Policy::load`], refusing a checkpoint whose hyperparameters are not
    /// `hyper`, its run's `config.json`.
    pub fn load_for(path: &Path, hyper: &Hyper) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        if *hyper != ck.header.hyper {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                "checkpoint {}: its network or hyperparameters differ from the run's config.json",
                path.display()
            ),
            ));
        }
        let actor = ck
            .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
            .context(format!("checkpoint {}", path.display()))?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }

    /// The run's policy from the checkpoint at `path`: the best validated
    /// actor if the run evaluated one, else the current actor.
    pub fn load(path: &Path) -> Result<Policy> {
        let ck = Checkpoint::read(path)?;
        let hyper = ck.header.hyper.clone();
        let actor = ck
            .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
            .context(format!("checkpoint {}", path.display()))?;
        Policy::from_actor(&actor, hyper.bn_eps)
    }
}

/// A tensor's numbers as `f32`s.
pub(super) fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    let t = t.f_to_kind(Kind::Float)?.f_contiguous()?;
    let n = t.numel();
    let mut v = vec![0.0f32; n];
    t.f_copy_data(&mut v, n)?;
    Ok(v)
}

/// The JSON header of a checkpoint: everything that is not a tensor.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Header {
    pub(super) hyper: Hyper,
    pub(super) counters: Counters,
    pub(super) rng: Rng,
    pub(super) noise: OuNoise,
    pub(super) actor_adam_t: i64,
    pub(super) critic_adam_t: i64,
    /// Adam steps of the second critic (`--twin-critics` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) critic2_adam_t: Option<i64>,
    pub(super) replay_next: usize,
    /// Name and shape of each tensor, in the order of the data that follows.
    pub(super) tensors: Vec<(String, Vec<i64>)>,
    pub(super) extra: serde_json::Value,
}

/// First bytes of every checkpoint file.
pub(super) const MAGIC: &[u8] = b"shellflip-ddpg-checkpoint-v1\n";

/// A checkpoint file read and verified: `MAGIC`, header length (u64 LE), the
/// JSON header, the tensors' `f32` LE data, then the SHA-256 of everything before.
pub(super) struct Checkpoint {
    pub(super) header: Header,
    /// Each tensor's numbers, in the header's order.
    pub(super) data: Vec<Vec<f32>>,
}

impl Checkpoint {
    pub(super) fn write<'a>(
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
            let mut f = std::fs::File::create(&tmp)?;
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

    pub(super) fn read(path: &Path) -> Result<Checkpoint> {
        let what = || format!("checkpoint {}", path.display());
        let bytes = crate::files::read_limited(
            path,
            "checkpoint",
            crate::files::MAX_CHECKPOINT_BYTES,
            Some(MAGIC),
        )?;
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
        Ok(Checkpoint { header, data })
    }

    /// Where the run's policy is: the best validated actor if there is one.
    pub(super) fn policy_prefix(&self) -> &'static str {
        if self.index("best_actor.l0.weight").is_ok() {
            "best_actor"
        } else {
            "actor"
        }
    }

    pub(super) fn index(&self, name: &str) -> Result<usize> {
        self.header
            .tensors
            .iter()
            .position(|(n, _)| n == name)
            .ok_or_else(|| {
                Error::of_kind(
                    ErrorKind::CorruptCheckpoint,
                    format!("has no tensor {name}"),
                )
            })
    }

    pub(super) fn shape(&self, name: &str) -> Result<Vec<i64>> {
        Ok(self.header.tensors[self.index(name)?].1.clone())
    }

    /// The numbers of tensor `name`, which must have shape `shape`.
    pub(super) fn data(&self, name: &str, shape: &[i64]) -> Result<&[f32]> {
        let i = self.index(name)?;
        let found = &self.header.tensors[i].1;
        if found != shape {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                    "{name} has shape {found:?}, expected {shape:?} (a network of another shape?)"
                ),
            ));
        }
        Ok(&self.data[i])
    }

    pub(super) fn tensor(&self, name: &str, shape: &[i64]) -> Result<Tensor> {
        Ok(Tensor::f_from_slice(self.data(name, shape)?)?.f_view(shape)?)
    }

    /// Network `prefix`, checked against the shapes `hidden` implies.
    pub(super) fn net(&self, prefix: &str, role: Role, hidden: &[usize]) -> Result<Net> {
        let layout = Layout::new(role, hidden);
        let tensors = layout.tensors();
        let mut params = Vec::with_capacity(layout.len);
        for (name, shape, _) in &tensors {
            params.extend_from_slice(self.data(&format!("{prefix}.{name}"), shape)?);
        }
        let mut stats = Vec::with_capacity(2 * FEAT_DIM);
        for name in STATS {
            stats.extend_from_slice(self.data(&format!("{prefix}.{name}"), &[FEAT_DIM as i64])?);
        }
        let expected = tensors.len() + STATS.len();
        let found = self
            .header
            .tensors
            .iter()
            .filter(|(n, _)| n.strip_prefix(prefix).is_some_and(|r| r.starts_with('.')))
            .count();
        if found != expected {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                "{prefix} has {found} tensors, expected {expected} (a network of another depth?)"
            ),
            ));
        }
        Ok(Net::from_numbers(layout, &params, &stats))
    }
}

/// The policy of the checkpoint at `path` (see [`Policy::load`]) as named
/// tensors plus `bn.eps`, for `export`.
pub fn actor_tensors(path: &Path) -> Result<Vec<(String, Tensor)>> {
    let ck = Checkpoint::read(path)?;
    let hyper = ck.header.hyper.clone();
    let actor = ck
        .net(ck.policy_prefix(), Role::Actor, &hyper.actor_hidden)
        .context(format!("checkpoint {}", path.display()))?;
    let mut out = actor.named();
    out.push(("bn.eps".into(), Tensor::from_slice(&[hyper.bn_eps as f32])));
    Ok(out)
}
