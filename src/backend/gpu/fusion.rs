//! Voxel fusion on the GPU (shaders/voxel_fusion.wgsl): per-voxel feature sums of points
//! grouped by `memory::Fusion::segments`, as `memory::Fusion` sums them on the CPU.

use super::device::{groups_1d, GpuBuffer, Shader};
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
