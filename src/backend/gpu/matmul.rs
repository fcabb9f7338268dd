//! `linear` on the GPU: `y[m, n] = x[m, k] · w[n, k]ᵀ (+ bias)` (shaders/matmul_core.wgsl,
//! with shaders/matmul.wgsl or shaders/matmul_f16.wgsl for the weights' storage): tiles with
//! vec4 loads where K is a multiple of 4, masked scalar loads elsewhere, and a split-K kernel
//! for thin products of at most 8 rows. With f16 weights on an adapter with matrix units
//! ([`Gpu::matrix_tiles`]) products of more rows go to shaders/matmul_coop.wgsl.

use super::device::{groups_1d, reducing, GpuBuffer, Reducing, Shader};
use super::Gpu;

const SHADER: Reducing = reducing!("matmul", "shaders/matmul.wgsl", "shaders/matmul_core.wgsl");
const SHADER_F16: Reducing = reducing!(
    "matmul_f16",
    "shaders/matmul_f16.wgsl",
    "shaders/matmul_core.wgsl"
);
const COOP: Shader = Shader {
    name: "matmul_coop",
    source: include_str!("../../../shaders/matmul_coop.wgsl"),
};
const TILE: usize = 64;
/// Rows up to which the `thin` kernel serves, and the output columns of one of its workgroups.
const THIN_ROWS: usize = 8;
const THIN_COLUMNS: usize = 8;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    m: u32,
    n: u32,
    k: u32,
    has_bias: u32,
    ldc: u32,
    col0: u32,
    pad: [u32; 2],
}

/// The storage type of a weight on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightStorage {
    F32,
    /// Half the memory and bandwidth; needs an adapter with SHADER_F16.
    F16,
}

/// A weight `[n, k]` on the device: blocks of `block_rows` output rows (the last may hold
/// fewer), each within the device's storage-binding limit.
pub struct GpuWeight {
    pub blocks: Vec<GpuBuffer>,
    pub block_rows: usize,
    pub storage: WeightStorage,
    pub n: usize,
    pub k: usize,
}

impl GpuWeight {
    /// Uploads `values [n, k]` in `storage`, split into as few blocks of whole rows as the
    /// device's binding limit allows (a multiple of the tile where a block holds more).
    pub fn upload(gpu: &Gpu, values: &[f32], n: usize, k: usize, storage: WeightStorage) -> Self {
        let row_bytes = (k.max(1) * if storage == WeightStorage::F16 { 2 } else { 4 }) as u64;
        let fit = (gpu.max_binding() / row_bytes) as usize;
        let block_rows = match fit {
            f if f >= n => n.max(1),
            f if f >= TILE => f / TILE * TILE,
            // A row alone over the limit: its dispatch is refused with the sizes.
            f => f.max(1),
        };
        let blocks = values
            .chunks(block_rows * k.max(1))
            .map(|b| match storage {
                WeightStorage::F16 => gpu.upload_f16(
                    &b.iter()
                        .map(|&v| half::f16::from_f32(v))
                        .collect::<Vec<_>>(),
                ),
                WeightStorage::F32 => gpu.upload(b),
            })
            .collect();
        Self {
            blocks,
            block_rows,
            storage,
            n,
            k,
        }
    }
}

/// Records `y = x wᵀ (+ bias)` for `x [m, k]`; `y` must hold `m * n` values.
pub fn linear(
    gpu: &Gpu,
    x: &GpuBuffer,
    m: usize,
    w: &GpuWeight,
    bias: Option<&GpuBuffer>,
    y: &GpuBuffer,
) {
    let shader = gpu.reducing(if w.storage == WeightStorage::F16 {
        SHADER_F16
    } else {
        SHADER
    });
    // Without a bias any buffer fills the binding; the kernel does not read it.
    let bias_buf = bias.unwrap_or(x);
    for (b, block) in w.blocks.iter().enumerate() {
        let col0 = b * w.block_rows;
        let n = w.block_rows.min(w.n - col0);
        let params = Params {
            m: m as u32,
            n: n as u32,
            k: w.k as u32,
            has_bias: u32::from(bias.is_some()),
            ldc: w.n as u32,
            col0: col0 as u32,
            pad: [0; 2],
        };
        let tiles = [n.div_ceil(TILE) as u32, m.div_ceil(TILE) as u32, 1];
        let (shader, entry, groups) = if m <= THIN_ROWS {
            (shader, "thin", groups_1d(n, THIN_COLUMNS))
        } else if w.storage == WeightStorage::F16 && gpu.matrix_tiles() {
            (COOP, "main", tiles)
        } else {
            (
                shader,
                if w.k.is_multiple_of(4) {
                    "main_vec4"
                } else {
                    "main"
                },
                tiles,
            )
        };
        gpu.dispatch(
            shader,
            entry,
            bytemuck::bytes_of(&params),
            &[x, block, bias_buf, y],
            groups,
        );
    }
}
