//! Foxglove's well-known schemas as protobuf: the messages a recording writes with them, and
//! each schema's `FileDescriptorSet` (the message's `.proto` file and the files it imports),
//! which MCAP stores as the channel's schema so that Foxglove, or any protobuf reader, decodes
//! the messages without the engine. Field numbers and types are those of Foxglove's published
//! `.proto` files; Python's protobuf decoder reading a recording checks the two agree.

use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FileDescriptorProto, FileDescriptorSet,
};

pub use prost::Message;
pub use prost_types::Timestamp;

#[derive(Clone, PartialEq, prost::Message)]
pub struct Vector3 {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct Quaternion {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
    #[prost(double, tag = "4")]
    pub w: f64,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct Pose {
    #[prost(message, optional, tag = "1")]
    pub position: Option<Vector3>,
    #[prost(message, optional, tag = "2")]
    pub orientation: Option<Quaternion>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct PoseInFrame {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub frame_id: String,
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Pose>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct FrameTransform {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub parent_frame_id: String,
    #[prost(string, tag = "3")]
    pub child_frame_id: String,
    #[prost(message, optional, tag = "4")]
    pub translation: Option<Vector3>,
    #[prost(message, optional, tag = "5")]
    pub rotation: Option<Quaternion>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct CameraCalibration {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "9")]
    pub frame_id: String,
    #[prost(fixed32, tag = "2")]
    pub width: u32,
    #[prost(fixed32, tag = "3")]
    pub height: u32,
    #[prost(string, tag = "4")]
    pub distortion_model: String,
    #[prost(double, repeated, tag = "5")]
    pub d: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    pub k: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    pub r: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    pub p: Vec<f64>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct RawImage {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "7")]
    pub frame_id: String,
    #[prost(fixed32, tag = "2")]
    pub width: u32,
    #[prost(fixed32, tag = "3")]
    pub height: u32,
    #[prost(string, tag = "4")]
    pub encoding: String,
    #[prost(fixed32, tag = "5")]
    pub step: u32,
    #[prost(bytes = "vec", tag = "6")]
    pub data: Vec<u8>,
}

/// `foxglove.PackedElementField.NumericType.FLOAT32`.
pub const FLOAT32: i32 = 7;

#[derive(Clone, PartialEq, prost::Message)]
pub struct PackedElementField {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(fixed32, tag = "2")]
    pub offset: u32,
    #[prost(int32, tag = "3")]
    pub r#type: i32,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct PointCloud {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub frame_id: String,
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Pose>,
    #[prost(fixed32, tag = "4")]
    pub point_stride: u32,
    #[prost(message, repeated, tag = "5")]
    pub fields: Vec<PackedElementField>,
    #[prost(bytes = "vec", tag = "6")]
    pub data: Vec<u8>,
}

/// One field of a `.proto` message: name, number, and what it holds.
struct F(&'static str, i32, Kind);

#[derive(Clone, Copy)]
enum Kind {
    Scalar(Type),
    Repeated(Type),
    /// A message, by its full name.
    Msg(&'static str),
    RepeatedMsg(&'static str),
    Enum(&'static str),
}

/// One `.proto` file: its path, package, imports, and its one message (with a nested enum, for
/// `PackedElementField`).
struct File {
    name: &'static str,
    package: &'static str,
    imports: &'static [&'static str],
    message: &'static str,
    fields: &'static [F],
    nested_enum: Option<(&'static str, &'static [(&'static str, i32)])>,
}

const TIMESTAMP: &str = "google/protobuf/timestamp.proto";
const VECTOR3: &str = "foxglove/Vector3.proto";
const QUATERNION: &str = "foxglove/Quaternion.proto";
const POSE: &str = "foxglove/Pose.proto";
const PACKED: &str = "foxglove/PackedElementField.proto";

use Kind::*;
use Type::{Bytes, Double, Fixed32, Int32, Int64, String as Str};

const FILES: &[File] = &[
    File {
        name: TIMESTAMP,
        package: "google.protobuf",
        imports: &[],
        message: "Timestamp",
        fields: &[F("seconds", 1, Scalar(Int64)), F("nanos", 2, Scalar(Int32))],
        nested_enum: None,
    },
    File {
        name: VECTOR3,
        package: "foxglove",
        imports: &[],
        message: "Vector3",
        fields: &[
            F("x", 1, Scalar(Double)),
            F("y", 2, Scalar(Double)),
            F("z", 3, Scalar(Double)),
        ],
        nested_enum: None,
    },
    File {
        name: QUATERNION,
        package: "foxglove",
        imports: &[],
        message: "Quaternion",
        fields: &[
            F("x", 1, Scalar(Double)),
            F("y", 2, Scalar(Double)),
            F("z", 3, Scalar(Double)),
            F("w", 4, Scalar(Double)),
        ],
        nested_enum: None,
    },
    File {
        name: POSE,
        package: "foxglove",
        imports: &[QUATERNION, VECTOR3],
        message: "Pose",
        fields: &[
            F("position", 1, Msg(".foxglove.Vector3")),
            F("orientation", 2, Msg(".foxglove.Quaternion")),
        ],
        nested_enum: None,
    },
    File {
        name: "foxglove/PoseInFrame.proto",
        package: "foxglove",
        imports: &[POSE, TIMESTAMP],
        message: "PoseInFrame",
        fields: &[
            F("timestamp", 1, Msg(".google.protobuf.Timestamp")),
            F("frame_id", 2, Scalar(Str)),
            F("pose", 3, Msg(".foxglove.Pose")),
        ],
        nested_enum: None,
    },
    File {
        name: "foxglove/FrameTransform.proto",
        package: "foxglove",
        imports: &[QUATERNION, VECTOR3, TIMESTAMP],
        message: "FrameTransform",
        fields: &[
            F("timestamp", 1, Msg(".google.protobuf.Timestamp")),
            F("parent_frame_id", 2, Scalar(Str)),
            F("child_frame_id", 3, Scalar(Str)),
            F("translation", 4, Msg(".foxglove.Vector3")),
            F("rotation", 5, Msg(".foxglove.Quaternion")),
        ],
        nested_enum: None,
    },
    File {
        name: "foxglove/CameraCalibration.proto",
        package: "foxglove",
        imports: &[TIMESTAMP],
        message: "CameraCalibration",
        fields: &[
            F("timestamp", 1, Msg(".google.protobuf.Timestamp")),
            F("frame_id", 9, Scalar(Str)),
            F("width", 2, Scalar(Fixed32)),
            F("height", 3, Scalar(Fixed32)),
            F("distortion_model", 4, Scalar(Str)),
            F("D", 5, Repeated(Double)),
            F("K", 6, Repeated(Double)),
            F("R", 7, Repeated(Double)),
            F("P", 8, Repeated(Double)),
        ],
        nested_enum: None,
    },
    File {
        name: "foxglove/RawImage.proto",
        package: "foxglove",
        imports: &[TIMESTAMP],
        message: "RawImage",
        fields: &[
            F("timestamp", 1, Msg(".google.protobuf.Timestamp")),
            F("frame_id", 7, Scalar(Str)),
            F("width", 2, Scalar(Fixed32)),
            F("height", 3, Scalar(Fixed32)),
            F("encoding", 4, Scalar(Str)),
            F("step", 5, Scalar(Fixed32)),
            F("data", 6, Scalar(Bytes)),
        ],
        nested_enum: None,
    },
    File {
        name: PACKED,
        package: "foxglove",
        imports: &[],
        message: "PackedElementField",
        fields: &[
            F("name", 1, Scalar(Str)),
            F("offset", 2, Scalar(Fixed32)),
            F("type", 3, Enum(".foxglove.PackedElementField.NumericType")),
        ],
        nested_enum: Some((
            "NumericType",
            &[
                ("UNKNOWN", 0),
                ("UINT8", 1),
                ("INT8", 2),
                ("UINT16", 3),
                ("INT16", 4),
                ("UINT32", 5),
                ("INT32", 6),
                ("FLOAT32", 7),
                ("FLOAT64", 8),
            ],
        )),
    },
    File {
        name: "foxglove/PointCloud.proto",
        package: "foxglove",
        imports: &[PACKED, POSE, TIMESTAMP],
        message: "PointCloud",
        fields: &[
            F("timestamp", 1, Msg(".google.protobuf.Timestamp")),
            F("frame_id", 2, Scalar(Str)),
            F("pose", 3, Msg(".foxglove.Pose")),
            F("point_stride", 4, Scalar(Fixed32)),
            F("fields", 5, RepeatedMsg(".foxglove.PackedElementField")),
            F("data", 6, Scalar(Bytes)),
        ],
        nested_enum: None,
    },
];

fn file_descriptor(f: &File) -> FileDescriptorProto {
    let field = |F(name, number, kind): &F| {
        let (label, ty, type_name) = match *kind {
            Scalar(t) => (Label::Optional, t, None),
            Repeated(t) => (Label::Repeated, t, None),
            Msg(n) => (Label::Optional, Type::Message, Some(n)),
            RepeatedMsg(n) => (Label::Repeated, Type::Message, Some(n)),
            Enum(n) => (Label::Optional, Type::Enum, Some(n)),
        };
        FieldDescriptorProto {
            name: Some(name.to_string()),
            number: Some(*number),
            label: Some(label as i32),
            r#type: Some(ty as i32),
            type_name: type_name.map(str::to_string),
            json_name: Some(name.to_string()),
            ..Default::default()
        }
    };
    let enum_type = f.nested_enum.map(|(name, values)| EnumDescriptorProto {
        name: Some(name.to_string()),
        value: values
            .iter()
            .map(|&(n, v)| EnumValueDescriptorProto {
                name: Some(n.to_string()),
                number: Some(v),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    });
    FileDescriptorProto {
        name: Some(f.name.to_string()),
        package: Some(f.package.to_string()),
        dependency: f.imports.iter().map(|s| s.to_string()).collect(),
        message_type: vec![DescriptorProto {
            name: Some(f.message.to_string()),
            field: f.fields.iter().map(field).collect(),
            enum_type: enum_type.into_iter().collect(),
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    }
}

/// The encoded `FileDescriptorSet` of schema `name` (`foxglove.RawImage`, ...): its file and
/// every file it imports, imports first. `None` for a name that is not one of the messages above.
pub fn descriptor_set(name: &str) -> Option<Vec<u8>> {
    let by_name = |path: &str| FILES.iter().find(|f| f.name == path);
    let root = FILES
        .iter()
        .find(|f| format!("{}.{}", f.package, f.message) == name)?;
    let mut order: Vec<&File> = vec![];
    fn visit<'a>(f: &'a File, by_name: &dyn Fn(&str) -> Option<&'a File>, out: &mut Vec<&'a File>) {
        if out.iter().any(|o| o.name == f.name) {
            return;
        }
        for i in f.imports {
            if let Some(d) = by_name(i) {
                visit(d, by_name, out);
            }
        }
        out.push(f);
    }
    visit(root, &by_name, &mut order);
    Some(
        FileDescriptorSet {
            file: order.into_iter().map(file_descriptor).collect(),
        }
        .encode_to_vec(),
    )
}
