//! DDPG (Lillicrap et al. 2016; the paper's section 3) in libtorch through tch,
//! with TD3's options (Fujimoto et al. 2018) and n-step returns.
//!
//! One file per part, in reading order: the hyperparameters ([`hyper`]), the
//! input [`features`](mod@features), the [`layout`] of a network's numbers, the two
//! networks ([`net`]) and their backward passes written out ([`backprop`]), [`adam`], the [`replay`]
//! buffer, the exploration [`noise`], the trained actor as plain numbers
//! ([`policy`]), the learner ([`agent`]: one training episode, Algorithm 1, and
//! one update, critic loss → actor loss → soft target update, the page to
//! read), and the [`checkpoint`] that resumes a run exactly. Each part saves
//! its own numbers into named [`tensors`] and restores itself from them
//! (`save_into`/`load_from`); the checkpoint only writes and verifies the file.
//!
//! Two designs differ from tch's own DDPG example, on purpose: each network's
//! trainable numbers are ONE flat leaf tensor (Adam, the soft update and the
//! checkpoint are then a few whole-tensor operations, not one per layer), and
//! Adam is written out (its moments go into the checkpoint, so a resumed run
//! continues bit for bit; `tch::nn::Adam` keeps them out of reach). A unit test
//! holds it to `nn::Adam`'s numbers. Design choices and deviations from the
//! paper: `docs/ddpg.md`.

pub mod adam;
pub mod agent;
pub mod backprop;
pub mod checkpoint;
pub mod features;
pub mod hyper;
pub mod layout;
pub mod net;
pub mod noise;
pub mod policy;
pub mod replay;
pub mod tensors;

pub use agent::{restart_seed, Agent, Counters, EpisodeStats, SecondCritic};
pub use checkpoint::{actor_tensors, WarmSource};
pub use features::{feature_names, features, joint_features, FEATURES, FEAT_DIM, JOINT_FEAT_DIM};
pub use hyper::Hyper;
pub use layout::{Dims, Layout, Role};
pub use net::Net;
pub use noise::OuNoise;
pub use policy::{Ddpg, Policy};
pub use replay::{record_step, End, Replay, Window};
