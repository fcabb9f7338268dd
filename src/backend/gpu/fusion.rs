//! Voxel fusion on the GPU (shaders/voxel_fusion.wgsl): per-voxel feature sums of points
//! grouped by `memory::Fusion::segments`, as `memory::Fusion` sums them on the CPU.

use super::device::{groups_1d, GpuBuffer, GpuError, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "voxel_fusion",
    source: include_str!("../../../shaders/voxel_fusion.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    segments: u32,
    d_f: u32,
    pad: [u32; 2],
}

/// `out [S, D_f]` = per segment, the sum of its points' features in `order`.
pub fn fuse_segments(
    gpu: &Gpu,
    features: &GpuBuffer,
    d_f: usize,
    order: &GpuBuffer,
    offsets: &GpuBuffer,
    out: &GpuBuffer,
) {
    let segments = offsets.len - 1;
    let params = Params {
        segments: segments as u32,
        d_f: d_f as u32,
        pad: [0; 2],
    };
    gpu.dispatch(
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[features, order, offsets, out],
        groups_1d(segments * d_f, 64),
    );
}

/// [`fuse_segments`] of values on the host: `cells [*, D_f]` the features, `order` each point's
/// cell grouped by segment, segment s being `order[offsets[s] .. offsets[s + 1]]`. Returns the
/// sums `[S, D_f]`.
pub fn sum_segments(
    gpu: &Gpu,
    cells: &[f32],
    d_f: usize,
    order: &[u32],
    offsets: &[u32],
) -> Result<Vec<f32>, GpuError> {
    let segments = offsets.len().saturating_sub(1);
    if segments == 0 || d_f == 0 {
        return Ok(vec![0.0; segments * d_f]);
    }
    let out = gpu.output(segments * d_f);
    fuse_segments(
        gpu,
        &gpu.input(cells),
        d_f,
        &gpu.input_u32(order),
        &gpu.input_u32(offsets),
        &out,
    );
    gpu.download(&out)
}
