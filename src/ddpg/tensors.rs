//! Named tensors: what each part of the learner saves its numbers into and
//! restores them from (a checkpoint's body), so that no part reaches into
//! another's fields.

use crate::error::{Error, ErrorKind, Result};
use tch::{Kind, Tensor};

/// Tensors by name, each with its shape and `f32` numbers, in the order they
/// were added (the order of a checkpoint's data).
#[derive(Debug, Clone, Default)]
pub struct Tensors {
    entries: Vec<(String, Vec<i64>, Vec<f32>)>,
}

impl Tensors {
    /// No tensors yet.
    pub fn new() -> Tensors {
        Tensors::default()
    }

    /// The tensors `names` (name and shape each) holding `data`, in that order
    /// (as a checkpoint file lists them).
    pub fn from_parts(names: Vec<(String, Vec<i64>)>, data: Vec<Vec<f32>>) -> Tensors {
        Tensors {
            entries: names
                .into_iter()
                .zip(data)
                .map(|((name, shape), d)| (name, shape, d))
                .collect(),
        }
    }

    /// Adds tensor `name` of `shape` with numbers `data`.
    pub fn push(&mut self, name: String, shape: Vec<i64>, data: Vec<f32>) {
        self.entries.push((name, shape, data));
    }

    /// Adds `t`'s numbers as tensor `name`, with `t`'s shape.
    pub fn push_tensor(&mut self, name: String, t: &Tensor) -> Result<()> {
        let data = to_vec(t)?;
        self.entries.push((name, t.size(), data));
        Ok(())
    }

    /// Each tensor's name and shape, in order.
    pub fn names(&self) -> Vec<(String, Vec<i64>)> {
        self.entries
            .iter()
            .map(|(n, s, _)| (n.clone(), s.clone()))
            .collect()
    }

    /// Each tensor's numbers, in order.
    pub fn data_in_order(&self) -> impl Iterator<Item = &[f32]> {
        self.entries.iter().map(|(_, _, d)| d.as_slice())
    }

    /// Whether there is a tensor `name`.
    pub fn has(&self, name: &str) -> bool {
        self.entries.iter().any(|(n, _, _)| n == name)
    }

    /// How many tensors are named `prefix.…`.
    pub fn count_under(&self, prefix: &str) -> usize {
        self.entries
            .iter()
            .filter(|(n, _, _)| n.strip_prefix(prefix).is_some_and(|r| r.starts_with('.')))
            .count()
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.entries
            .iter()
            .position(|(n, _, _)| n == name)
            .ok_or_else(|| {
                Error::of_kind(
                    ErrorKind::CorruptCheckpoint,
                    format!("has no tensor {name}"),
                )
            })
    }

    /// The shape of tensor `name`.
    pub fn shape(&self, name: &str) -> Result<Vec<i64>> {
        Ok(self.entries[self.index(name)?].1.clone())
    }

    /// The numbers of tensor `name`, which must have shape `shape`.
    pub fn data(&self, name: &str, shape: &[i64]) -> Result<&[f32]> {
        let (_, found, data) = &self.entries[self.index(name)?];
        if found != shape {
            return Err(Error::of_kind(
                ErrorKind::CheckpointMismatch,
                format!(
                    "{name} has shape {found:?}, expected {shape:?} (a network of another shape?)"
                ),
            ));
        }
        Ok(data)
    }

    /// Tensor `name`, which must have shape `shape`, as a libtorch tensor.
    pub fn tensor(&self, name: &str, shape: &[i64]) -> Result<Tensor> {
        Ok(Tensor::f_from_slice(self.data(name, shape)?)?.f_view(shape)?)
    }
}

/// A tensor's numbers as `f32`s.
fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    let t = t.f_to_kind(Kind::Float)?.f_contiguous()?;
    let n = t.numel();
    let mut v = vec![0.0f32; n];
    t.f_copy_data(&mut v, n)?;
    Ok(v)
}
