//! The topics of a recording and their schemas. Where Foxglove has a well-known schema (images,
//! calibration, transforms, poses, point clouds) the channel uses it, in protobuf
//! ([`super::foxglove`]), so a recording opens in Foxglove; the engine's own messages are JSON
//! with a JSON Schema, their byte fields base64. Per step `s` (log time `s * 100 ms`):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/episode` | `glam.Episode` | the episode (once, at step 0) |
//! | `/map/config` | `glam.MapConfig` | the perception that made the map, to rebuild it (once, at step 0) |
//! | `/camera/{view}/depth` | `foxglove.RawImage` | depth, `32FC1`, metres (0: none) |
//! | `/camera/{view}/rgb` | `foxglove.RawImage` | colour, `rgb8` |
//! | `/camera/{view}/semantics` | `foxglove.RawImage` | instance ids, `mono16` ([`semantic_code`]) |
//! | `/camera/{view}/calibration` | `foxglove.CameraCalibration` | intrinsics |
//! | `/tf` | `foxglove.FrameTransform` | `world -> base_link`, and `base_link -> camera_{view}` |
//! | `/robot/pose` | `foxglove.PoseInFrame` | the robot in `world` |
//! | `/robot/action` | `glam.Action` | the action taken after this step's observation |
//! | `/detections` | `glam.Detections` | the detector's output (view, category, confidence, mask) |
//! | `/map/check` | `glam.MapCheck` | the pose as f32 bits, and the map tokens' count and digest after this step's update |
//! | `/map/new_tokens` | `foxglove.PointCloud` | the centres of the map tokens first seen at this step (in Foxglove, a decay time shows the map grow) |
//! | `/exploration/frontiers` | `glam.Frontiers` | the frontiers met at this step, tied to the map update of the same step |
//! | `/expert/walk` | `glam.ExpertWalk` | in an agent's recording made with `--relabel`: the poses the expert's shortest walk from this step's pose reaches after each of its next actions (DAgger's labels) |
//!
//! The map's features are not written: reading rebuilds them from the frames
//! ([`crate::nav::MapConfig`]).

use crate::sim::ROOM_SURFACES;

pub const EPISODE: &str = "/episode";
pub const TF: &str = "/tf";
pub const POSE: &str = "/robot/pose";
pub const ACTION: &str = "/robot/action";
pub const DETECTIONS: &str = "/detections";
pub const MAP_CONFIG: &str = "/map/config";
pub const MAP_CHECK: &str = "/map/check";
pub const NEW_TOKENS: &str = "/map/new_tokens";
pub const FRONTIERS: &str = "/exploration/frontiers";
pub const EXPERT_WALK: &str = "/expert/walk";

/// The topic of one camera's `kind` of message (`depth`, `rgb`, `semantics`, `calibration`).
pub fn camera(view: &str, kind: &str) -> String {
    format!("/camera/{view}/{kind}")
}

/// Room surface ids (from [`ROOM_SURFACES`]) are coded from the top of mono16 down.
const SURFACE_CODES: u32 = 64;

/// An instance id's mono16 code: ids below `65536 - 64` as they are, room surface k as
/// `65535 - k`; `None` for an id that fits neither.
pub fn semantic_code(id: u32) -> Option<u16> {
    match id.checked_sub(ROOM_SURFACES) {
        Some(k) if k < SURFACE_CODES => Some(65535 - k as u16),
        None if id < 65536 - SURFACE_CODES => Some(id as u16),
        _ => None,
    }
}

/// The instance id of a mono16 code.
pub fn semantic_id(code: u16) -> u32 {
    let k = 65535 - u32::from(code);
    if k < SURFACE_CODES {
        ROOM_SURFACES + k
    } else {
        u32::from(code)
    }
}

/// Nanoseconds per step in log time.
pub const STEP_NS: u64 = 100_000_000;

/// The JSON Schema of a schema name.
pub fn schema(name: &str) -> String {
    let object = |props: String| format!(r#"{{"type":"object","properties":{{{props}}}}}"#);
    match name {
        "glam.Action" => object(r#""step":{"type":"integer"},"action":{"type":"string"}"#.into()),
        "glam.Episode" => r#"{"type":"object"}"#.into(),
        "glam.Detections" => object(
            r#""step":{"type":"integer"},"detections":{"type":"array","items":{"type":"object","properties":{"view":{"type":"integer"},"category":{"type":"string"},"confidence":{"type":"number"},"pixels":{"type":"string","contentEncoding":"base64"}}}}"#.into(),
        ),
        "glam.MapCheck" => object(
            r#""step":{"type":"integer"},"pose":{"type":"array","items":{"type":"number"}},"tokens":{"type":"integer"},"digest":{"type":"string"}"#.into(),
        ),
        "glam.MapConfig" => object(
            r#""d_f":{"type":"integer"},"voxel_size":{"type":"number"},"token_size":{"type":"number"},"max_range":{"type":"number"},"mask_stride":{"type":"integer"},"views":{"type":"array","items":{"type":"string"}}"#.into(),
        ),
        "glam.Frontiers" => object(
            r#""step":{"type":"integer"},"frontiers":{"type":"array","items":{"type":"object","properties":{"centroid":{"type":"array"},"target":{"type":"array"},"cells":{"type":"integer"}}}}"#.into(),
        ),
        "glam.ExpertWalk" => object(
            r#""step":{"type":"integer"},"poses":{"type":"array","items":{"type":"array","items":{"type":"number"}}}"#.into(),
        ),
        _ => r#"{"type":"object"}"#.into(),
    }
}
