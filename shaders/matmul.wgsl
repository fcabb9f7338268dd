// f32 weights for matmul_core.wgsl, which is appended to this file.

@group(0) @binding(2) var<storage, read> b: array<f32>;

fn load_b(i: u32) -> f32 {
    return b[i];
}
