// f16 weights (adapters with SHADER_F16) for matmul_core.wgsl, which is appended to this file:
// B is widened to f32 as it is staged; accumulation stays f32.
enable f16;

@group(0) @binding(2) var<storage, read> b: array<f16>;

fn load_b(i: u32) -> f32 {
    return f32(b[i]);
}
