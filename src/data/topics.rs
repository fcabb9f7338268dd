//! The topics of a recording and their schemas. Messages are JSON; where Foxglove has a
//! well-known schema (images, calibration, transforms, poses, point clouds) the channel uses it
//! by name, so a recording opens in Foxglove; byte fields are base64, as Foxglove's JSON
//! encoding has them. Per step `s` (log time `s * 100 ms`):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/episode` | `glam.Episode` | the episode (once, at step 0) |
//! | `/camera/{view}/depth` | `foxglove.RawImage` | depth, `32FC1`, metres (0: none) |
//! | `/camera/{view}/rgb` | `foxglove.RawImage` | colour, `rgb8` |
//! | `/camera/{view}/semantics` | `foxglove.RawImage` | instance ids, `mono16` |
//! | `/camera/{view}/calibration` | `foxglove.CameraCalibration` | intrinsics |
//! | `/tf` | `foxglove.FrameTransform` | `world -> base_link`, and `base_link -> camera_{view}` |
//! | `/robot/pose` | `foxglove.PoseInFrame` | the robot in `world` |
//! | `/robot/action` | `glam.Action` | the action taken after this step's observation |
//! | `/detections` | `glam.Detections` | the detector's output (view, category, confidence, mask) |
//! | `/map/tokens` | `foxglove.PointCloud` | the derived map features: token-voxel centres with D_f floats |
//! | `/exploration/frontiers` | `glam.Frontiers` | the frontiers met at this step, tied to the map update of the same step |

pub const EPISODE: &str = "/episode";
pub const TF: &str = "/tf";
pub const POSE: &str = "/robot/pose";
pub const ACTION: &str = "/robot/action";
pub const DETECTIONS: &str = "/detections";
pub const TOKENS: &str = "/map/tokens";
pub const FRONTIERS: &str = "/exploration/frontiers";

/// Nanoseconds per step in log time.
pub const STEP_NS: u64 = 100_000_000;

const TIME: &str = r#""timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}}"#;
const VEC3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;

/// The JSON Schema of a schema name.
pub fn schema(name: &str) -> String {
    let object = |props: String| format!(r#"{{"type":"object","properties":{{{props}}}}}"#);
    match name {
        "foxglove.RawImage" => object(format!(
            r#"{TIME},"frame_id":{{"type":"string"}},"width":{{"type":"integer"}},"height":{{"type":"integer"}},"encoding":{{"type":"string"}},"step":{{"type":"integer"}},"data":{{"type":"string","contentEncoding":"base64"}}"#
        )),
        "foxglove.CameraCalibration" => object(format!(
            r#"{TIME},"frame_id":{{"type":"string"}},"width":{{"type":"integer"}},"height":{{"type":"integer"}},"distortion_model":{{"type":"string"}},"D":{{"type":"array","items":{{"type":"number"}}}},"K":{{"type":"array","items":{{"type":"number"}}}},"R":{{"type":"array","items":{{"type":"number"}}}},"P":{{"type":"array","items":{{"type":"number"}}}}"#
        )),
        "foxglove.FrameTransform" => object(format!(
            r#"{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}"#
        )),
        "foxglove.PoseInFrame" => object(format!(
            r#"{TIME},"frame_id":{{"type":"string"}},"pose":{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}"#
        )),
        "foxglove.PointCloud" => object(format!(
            r#"{TIME},"frame_id":{{"type":"string"}},"pose":{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}},"point_stride":{{"type":"integer"}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer"}},"type":{{"type":"integer"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}"#
        )),
        "glam.Action" => object(r#""step":{"type":"integer"},"action":{"type":"string"}"#.into()),
        "glam.Episode" => r#"{"type":"object"}"#.into(),
        "glam.Detections" => object(
            r#""step":{"type":"integer"},"detections":{"type":"array","items":{"type":"object","properties":{"view":{"type":"integer"},"category":{"type":"string"},"confidence":{"type":"number"},"pixels":{"type":"string","contentEncoding":"base64"}}}}"#.into(),
        ),
        "glam.Frontiers" => object(
            r#""step":{"type":"integer"},"frontiers":{"type":"array","items":{"type":"object","properties":{"centroid":{"type":"array"},"target":{"type":"array"},"cells":{"type":"integer"}}}}"#.into(),
        ),
        _ => r#"{"type":"object"}"#.into(),
    }
}
