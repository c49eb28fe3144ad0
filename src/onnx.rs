//! The trained actor as one ONNX graph (`shellflip export RUN --onnx`): the
//! raw observation in, the action in [−1, 1] out, for ONNX Runtime on the
//! robot's computer.
//!
//! libtorch has no ONNX exporter, so the graph is written here, from the
//! actor's numbers, with the ONNX protobuf messages it needs declared as
//! `prost` messages (field numbers of `onnx.proto`). The graph does what the
//! Rust policy does (`ddpg::Policy`): the features of the observation
//! (φ as sin φ, cos φ), batch norm with its running statistics — folded into
//! the first layer —, the hidden layers with ReLU and the output with tanh.

use crate::error::{Error, Result};
use prost::Message;

/// ONNX's IR version and operator set the graph is written for (ONNX
/// Runtime 1.x reads both).
const IR_VERSION: i64 = 8;
const OPSET: i64 = 17;
/// `TensorProto.DataType`: FLOAT and INT64.
const FLOAT: i32 = 1;
const INT64: i32 = 7;
/// `AttributeProto.AttributeType`: INT.
const ATTR_INT: i32 = 2;

#[derive(Clone, PartialEq, Message)]
struct ModelProto {
    #[prost(int64, tag = "1")]
    ir_version: i64,
    #[prost(string, tag = "2")]
    producer_name: String,
    #[prost(string, tag = "3")]
    producer_version: String,
    #[prost(string, tag = "6")]
    doc_string: String,
    #[prost(message, optional, tag = "7")]
    graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "8")]
    opset_import: Vec<OperatorSetIdProto>,
    #[prost(message, repeated, tag = "14")]
    metadata_props: Vec<StringStringEntryProto>,
}

#[derive(Clone, PartialEq, Message)]
struct OperatorSetIdProto {
    #[prost(string, tag = "1")]
    domain: String,
    #[prost(int64, tag = "2")]
    version: i64,
}

#[derive(Clone, PartialEq, Message)]
struct StringStringEntryProto {
    #[prost(string, tag = "1")]
    key: String,
    #[prost(string, tag = "2")]
    value: String,
}

#[derive(Clone, PartialEq, Message)]
struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    node: Vec<NodeProto>,
    #[prost(string, tag = "2")]
    name: String,
    #[prost(message, repeated, tag = "5")]
    initializer: Vec<TensorProto>,
    #[prost(message, repeated, tag = "11")]
    input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    output: Vec<ValueInfoProto>,
}

#[derive(Clone, PartialEq, Message)]
struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    output: Vec<String>,
    #[prost(string, tag = "3")]
    name: String,
    #[prost(string, tag = "4")]
    op_type: String,
    #[prost(message, repeated, tag = "5")]
    attribute: Vec<AttributeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct AttributeProto {
    #[prost(string, tag = "1")]
    name: String,
    #[prost(int64, tag = "3")]
    i: i64,
    #[prost(int32, tag = "20")]
    r#type: i32,
}

#[derive(Clone, PartialEq, Message)]
struct TensorProto {
    #[prost(int64, repeated, tag = "1")]
    dims: Vec<i64>,
    #[prost(int32, tag = "2")]
    data_type: i32,
    #[prost(float, repeated, tag = "4")]
    float_data: Vec<f32>,
    #[prost(int64, repeated, tag = "7")]
    int64_data: Vec<i64>,
    #[prost(string, tag = "8")]
    name: String,
}

#[derive(Clone, PartialEq, Message)]
struct ValueInfoProto {
    #[prost(string, tag = "1")]
    name: String,
    #[prost(message, optional, tag = "2")]
    r#type: Option<TypeProto>,
    #[prost(string, tag = "3")]
    doc_string: String,
}

#[derive(Clone, PartialEq, Message)]
struct TypeProto {
    #[prost(message, optional, tag = "1")]
    tensor_type: Option<TensorTypeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct TensorTypeProto {
    #[prost(int32, tag = "1")]
    elem_type: i32,
    #[prost(message, optional, tag = "2")]
    shape: Option<TensorShapeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct TensorShapeProto {
    #[prost(message, repeated, tag = "1")]
    dim: Vec<Dimension>,
}

#[derive(Clone, PartialEq, Message)]
struct Dimension {
    #[prost(int64, optional, tag = "1")]
    dim_value: Option<i64>,
    #[prost(string, optional, tag = "2")]
    dim_param: Option<String>,
}

/// One dense layer of the actor: `weight` is `outputs × inputs`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl Dense {
    /// Its number of outputs.
    fn outputs(&self) -> usize {
        self.bias.len()
    }

    /// Its number of inputs.
    fn inputs(&self) -> usize {
        self.weight.len() / self.bias.len().max(1)
    }
}

/// The actor the graph computes, as the Rust policy holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Actor {
    /// Batch norm's per-feature scale and shift, the running statistics folded in:
    /// `scale = γ / √(var + ε)`, `shift = β − mean·scale`.
    pub bn_scale: Vec<f32>,
    pub bn_shift: Vec<f32>,
    /// The dense layers; every one but the last is followed by ReLU, the last by tanh.
    pub layers: Vec<Dense>,
}

/// How the graph reads the observation: its length, where φ is, and for
/// every feature the observation entry it copies (`None` for sin φ and cos φ).
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    pub obs_dim: usize,
    /// Index of φ in the observation.
    pub phi: usize,
    /// Index of sin φ and of cos φ in the features.
    pub sin_phi: usize,
    pub cos_phi: usize,
    /// For each feature, the observation entry it is (or `None`).
    pub copies: Vec<Option<usize>>,
    /// Numbers in the action the graph outputs (1 in the 1-D mode, 8 in the joints mode).
    pub actions: usize,
}

/// The ONNX model of `actor` reading observations as `features` says, with
/// `metadata` as the model's metadata properties, encoded as protobuf.
/// Input `observation` (float32, batch × obs_dim), output `action` (float32,
/// batch × the output layer's width: 1 in the 1-D mode, 8 in the joints mode).
pub fn actor_model(
    actor: &Actor,
    features: &Features,
    metadata: &[(String, String)],
) -> Result<Vec<u8>> {
    let feat_dim = features.copies.len();
    check(actor, feat_dim, features.actions)?;
    let mut init = Vec::new();
    // features = observation · select + [sin φ, cos φ] · trig
    let mut select = vec![0f32; features.obs_dim * feat_dim];
    for (f, copy) in features.copies.iter().enumerate() {
        if let Some(o) = copy {
            select[o * feat_dim + f] = 1.0;
        }
    }
    let mut trig = vec![0f32; 2 * feat_dim];
    trig[features.sin_phi] = 1.0;
    trig[feat_dim + features.cos_phi] = 1.0;
    init.push(floats("select", &[features.obs_dim, feat_dim], select));
    init.push(floats("trig", &[2, feat_dim], trig));
    init.push(ints("phi_start", &[features.phi as i64]));
    init.push(ints("phi_end", &[features.phi as i64 + 1]));
    init.push(ints("axis1", &[1]));
    let mut nodes = vec![
        node("MatMul", &["observation", "select"], "copied", &[]),
        node(
            "Slice",
            &["observation", "phi_start", "phi_end", "axis1"],
            "phi",
            &[],
        ),
        node("Sin", &["phi"], "sin_phi", &[]),
        node("Cos", &["phi"], "cos_phi", &[]),
        node("Concat", &["sin_phi", "cos_phi"], "sin_cos", &[("axis", 1)]),
        node("MatMul", &["sin_cos", "trig"], "trig_features", &[]),
        node("Add", &["copied", "trig_features"], "features", &[]),
    ];
    let mut h = "features".to_string();
    let last = actor.layers.len() - 1;
    for (k, layer) in actor.layers.iter().enumerate() {
        let (weight, bias) = if k == 0 {
            fold_batch_norm(layer, &actor.bn_scale, &actor.bn_shift)
        } else {
            (layer.weight.clone(), layer.bias.clone())
        };
        let (w, b) = (format!("l{k}.weight"), format!("l{k}.bias"));
        init.push(floats(&w, &[layer.outputs(), layer.inputs()], weight));
        init.push(floats(&b, &[layer.outputs()], bias));
        let pre = format!("l{k}.pre");
        nodes.push(node("Gemm", &[&h, &w, &b], &pre, &[("transB", 1)]));
        let out = if k == last {
            "action".to_string()
        } else {
            format!("l{k}.out")
        };
        nodes.push(node(
            if k == last { "Tanh" } else { "Relu" },
            &[&pre],
            &out,
            &[],
        ));
        h = out;
    }
    let model = ModelProto {
        ir_version: IR_VERSION,
        producer_name: "shellflip".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "shellflip's trained DDPG actor: observation in, action in [-1, 1] out".into(),
        graph: Some(GraphProto {
            node: nodes,
            name: "shellflip_actor".into(),
            initializer: init,
            input: vec![value(
                "observation",
                features.obs_dim,
                "the raw observation, in the order of the metadata's observation_fields",
            )],
            output: vec![value(
                "action",
                actor.layers[last].outputs(),
                "the action in [-1, 1], one number per actuated target",
            )],
        }),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        metadata_props: metadata
            .iter()
            .map(|(key, value)| StringStringEntryProto {
                key: key.clone(),
                value: value.clone(),
            })
            .collect(),
    };
    Ok(model.encode_to_vec())
}

/// The first layer with batch norm folded in: `W·(s⊙x + t) + b =
/// (W·diag s)·x + (W·t + b)`.
fn fold_batch_norm(layer: &Dense, scale: &[f32], shift: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let n = layer.inputs();
    let mut weight = layer.weight.clone();
    let mut bias = layer.bias.clone();
    for (o, b) in bias.iter_mut().enumerate() {
        let row = &mut weight[o * n..(o + 1) * n];
        let mut acc = f64::from(*b);
        for (w, (s, t)) in row.iter_mut().zip(scale.iter().zip(shift)) {
            acc += f64::from(*w) * f64::from(*t);
            *w *= s;
        }
        *b = acc as f32;
    }
    (weight, bias)
}

/// A one-line error unless the layers chain from `feat_dim` inputs to one output.
fn check(actor: &Actor, feat_dim: usize, actions: usize) -> Result<()> {
    let bad = |what: String| Err(Error::new(format!("the actor cannot be exported: {what}")));
    if actor.bn_scale.len() != feat_dim || actor.bn_shift.len() != feat_dim {
        return bad(format!(
            "batch norm of {} features, the observation gives {feat_dim}",
            actor.bn_scale.len()
        ));
    }
    let mut inputs = feat_dim;
    for (k, l) in actor.layers.iter().enumerate() {
        if l.bias.is_empty() || l.weight.len() != l.bias.len() * inputs {
            return bad(format!("layer {k} does not take {inputs} inputs"));
        }
        inputs = l.outputs();
    }
    if actor.layers.is_empty() || inputs != actions {
        return bad(format!(
            "the last layer gives {inputs} outputs, the action is {actions}"
        ));
    }
    Ok(())
}

fn node(op: &str, inputs: &[&str], output: &str, attrs: &[(&str, i64)]) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_string()],
        name: output.to_string(),
        op_type: op.to_string(),
        attribute: attrs
            .iter()
            .map(|&(name, i)| AttributeProto {
                name: name.to_string(),
                i,
                r#type: ATTR_INT,
            })
            .collect(),
    }
}

fn floats(name: &str, dims: &[usize], data: Vec<f32>) -> TensorProto {
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: data,
        int64_data: Vec::new(),
        name: name.to_string(),
    }
}

fn ints(name: &str, data: &[i64]) -> TensorProto {
    TensorProto {
        dims: vec![data.len() as i64],
        data_type: INT64,
        float_data: Vec::new(),
        int64_data: data.to_vec(),
        name: name.to_string(),
    }
}

/// A float32 tensor of shape (batch, `width`), the batch left open.
fn value(name: &str, width: usize, doc: &str) -> ValueInfoProto {
    let dim = |v: Option<i64>, p: Option<&str>| Dimension {
        dim_value: v,
        dim_param: p.map(str::to_string),
    };
    ValueInfoProto {
        name: name.to_string(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto {
                    dim: vec![dim(None, Some("batch")), dim(Some(width as i64), None)],
                }),
            }),
        }),
        doc_string: doc.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_norm_folds_into_the_first_layer() {
        let layer = Dense {
            weight: vec![1.0, 2.0, -1.0, 0.5],
            bias: vec![0.1, -0.2],
        };
        let (scale, shift) = ([2.0, -1.0], [0.5, 3.0]);
        let (w, b) = fold_batch_norm(&layer, &scale, &shift);
        let x = [0.3f32, -0.7];
        for o in 0..2 {
            let h: Vec<f32> = (0..2).map(|i| x[i] * scale[i] + shift[i]).collect();
            let plain: f32 =
                layer.bias[o] + (0..2).map(|i| layer.weight[2 * o + i] * h[i]).sum::<f32>();
            let folded: f32 = b[o] + (0..2).map(|i| w[2 * o + i] * x[i]).sum::<f32>();
            assert!((plain - folded).abs() < 1e-6, "{plain} {folded}");
        }
    }

    #[test]
    fn a_mis_shaped_actor_is_refused() {
        let features = Features {
            obs_dim: 2,
            phi: 1,
            sin_phi: 1,
            cos_phi: 2,
            copies: vec![Some(0), None, None],
            actions: 1,
        };
        let actor = Actor {
            bn_scale: vec![1.0; 3],
            bn_shift: vec![0.0; 3],
            layers: vec![Dense {
                weight: vec![1.0; 4],
                bias: vec![0.0; 2],
            }],
        };
        let err = actor_model(&actor, &features, &[]).unwrap_err();
        assert!(
            err.to_string().contains("layer 0 does not take 3 inputs"),
            "{err}"
        );
    }
}
