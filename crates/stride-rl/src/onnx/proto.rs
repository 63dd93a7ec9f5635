//! A write-only Protocol Buffers encoder for the few ONNX messages the export writes (`ModelProto`,
//! `GraphProto`, `NodeProto`, `AttributeProto`, `TensorProto`, `ValueInfoProto` and the types and
//! entries inside them), field numbers from `onnx/onnx.proto` (IR version 8 and later).
//!
//! Hand-written because the crates that carry the ONNX schema either generate it at build time with
//! `prost-build`, which needs a `protoc` binary on every machine that builds stride, or ship a large
//! generated schema plus a protobuf runtime (`onnx-protobuf`, MPL-2.0) for what is here varints and
//! length-prefixed bytes; writing needs no parser, and the export test reads every file back with
//! the `onnx` package's own decoder and checker.

/// One message being encoded: its fields in order.
#[derive(Debug, Default, Clone)]
pub struct Msg(Vec<u8>);

const VARINT: u32 = 0;
const LEN: u32 = 2;
const FIXED32: u32 = 5;

impl Msg {
    /// An empty message.
    pub fn new() -> Msg {
        Msg::default()
    }

    /// The encoded bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.0
    }

    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.0.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.0.push(v as u8);
    }

    fn key(&mut self, field: u32, wire: u32) {
        self.varint(u64::from(field << 3 | wire));
    }

    /// An `int32`/`int64` field (negative values take ten bytes, as protobuf's two's complement).
    pub fn int(&mut self, field: u32, v: i64) -> &mut Msg {
        self.key(field, VARINT);
        self.varint(v as u64);
        self
    }

    /// A `float` field.
    pub fn float(&mut self, field: u32, v: f32) -> &mut Msg {
        self.key(field, FIXED32);
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `bytes` field.
    pub fn bytes(&mut self, field: u32, b: &[u8]) -> &mut Msg {
        self.key(field, LEN);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
        self
    }

    /// A `string` field.
    pub fn str(&mut self, field: u32, s: &str) -> &mut Msg {
        self.bytes(field, s.as_bytes())
    }

    /// An embedded message field.
    pub fn msg(&mut self, field: u32, m: &Msg) -> &mut Msg {
        self.bytes(field, &m.0)
    }
}

/// `TensorProto.DataType.FLOAT`.
pub const FLOAT: i64 = 1;
/// `AttributeProto.AttributeType.FLOAT`.
const ATTR_FLOAT: i64 = 1;

/// A float32 `TensorProto` (an initializer) of shape `dims`, data in `raw_data` (little-endian).
pub fn tensor(name: &str, dims: &[usize], data: &[f32]) -> Msg {
    debug_assert_eq!(dims.iter().product::<usize>(), data.len());
    let mut t = Msg::new();
    for &d in dims {
        t.int(1, d as i64);
    }
    t.int(2, FLOAT).str(8, name);
    let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
    t.bytes(9, &raw);
    t
}

/// A node attribute.
pub enum Attr {
    /// A float attribute.
    Float(&'static str, f32),
}

/// A `NodeProto` of the default domain.
pub fn node(op: &str, name: &str, inputs: &[&str], outputs: &[&str], attrs: &[Attr]) -> Msg {
    let mut n = Msg::new();
    for i in inputs {
        n.str(1, i);
    }
    for o in outputs {
        n.str(2, o);
    }
    n.str(3, name).str(4, op);
    for a in attrs {
        let mut m = Msg::new();
        match *a {
            Attr::Float(k, v) => m.str(1, k).float(2, v).int(20, ATTR_FLOAT),
        };
        n.msg(5, &m);
    }
    n
}

/// One dimension of a graph input or output.
pub enum Dim<'a> {
    /// A fixed size.
    Fixed(usize),
    /// A symbolic size (`dim_param`), e.g. the batch.
    Named(&'a str),
}

/// A float32 tensor `ValueInfoProto` (a graph input or output).
pub fn value_info(name: &str, dims: &[Dim]) -> Msg {
    let mut shape = Msg::new();
    for d in dims {
        let mut dim = Msg::new();
        match d {
            Dim::Fixed(v) => dim.int(1, *v as i64),
            Dim::Named(p) => dim.str(2, p),
        };
        shape.msg(1, &dim);
    }
    let mut tensor_type = Msg::new();
    tensor_type.int(1, FLOAT).msg(2, &shape);
    let mut ty = Msg::new();
    ty.msg(1, &tensor_type);
    let mut v = Msg::new();
    v.str(1, name).msg(2, &ty);
    v
}

/// The parts of a `GraphProto`.
pub struct Graph {
    /// Graph name.
    pub name: String,
    /// Nodes in topological order.
    pub nodes: Vec<Msg>,
    /// Constant tensors.
    pub initializers: Vec<Msg>,
    /// Graph inputs.
    pub inputs: Vec<Msg>,
    /// Graph outputs.
    pub outputs: Vec<Msg>,
    /// Description.
    pub doc: String,
}

/// The parts of a `ModelProto` besides its graph.
pub struct ModelInfo<'a> {
    /// `ir_version`.
    pub ir_version: i64,
    /// Version of the default (`ai.onnx`) operator set.
    pub opset: i64,
    /// Producer name and version.
    pub producer: (&'a str, &'a str),
    /// Description.
    pub doc: &'a str,
    /// `metadata_props` key/value pairs, in order.
    pub metadata: &'a [(String, String)],
}

/// Encodes a whole `ModelProto`.
pub fn model(info: &ModelInfo, graph: &Graph) -> Vec<u8> {
    let mut g = Msg::new();
    for n in &graph.nodes {
        g.msg(1, n);
    }
    g.str(2, &graph.name);
    for t in &graph.initializers {
        g.msg(5, t);
    }
    g.str(10, &graph.doc);
    for i in &graph.inputs {
        g.msg(11, i);
    }
    for o in &graph.outputs {
        g.msg(12, o);
    }
    let mut opset = Msg::new();
    opset.str(1, "").int(2, info.opset);
    let mut m = Msg::new();
    m.int(1, info.ir_version)
        .str(2, info.producer.0)
        .str(3, info.producer.1)
        .str(6, info.doc)
        .msg(7, &g)
        .msg(8, &opset);
    for (k, v) in info.metadata {
        let mut e = Msg::new();
        e.str(1, k).str(2, v);
        m.msg(14, &e);
    }
    m.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_the_protobuf_spec_examples() {
        // From the protobuf encoding guide: field 1 = 150 is 08 96 01; field 2 = "testing" is 12 07 ….
        let mut m = Msg::new();
        m.int(1, 150);
        assert_eq!(m.clone().into_bytes(), [0x08, 0x96, 0x01]);
        let mut s = Msg::new();
        s.str(2, "testing");
        assert_eq!(
            s.into_bytes(),
            [0x12, 0x07, b't', b'e', b's', b't', b'i', b'n', b'g']
        );
        // Negative int64: ten bytes, 0xff… 0x01.
        let mut n = Msg::new();
        n.int(1, -1);
        let b = n.into_bytes();
        assert_eq!(b.len(), 11);
        assert_eq!(b[10], 0x01);
        let mut f = Msg::new();
        f.float(2, 1.0);
        assert_eq!(f.into_bytes(), [0x15, 0x00, 0x00, 0x80, 0x3f]);
    }
}
