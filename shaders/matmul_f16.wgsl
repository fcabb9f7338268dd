// f16 weights (adapters with SHADER_F16) for matmul_core.wgsl, which is appended to this file:
// B is widened to f32 as it is loaded; accumulation stays f32. Buffers are whole vec4s.
enable f16;

@group(0) @binding(2) var<storage, read> b: array<vec4<f16>>;

fn load_b(i: u32) -> f32 {
    return f32(b[i >> 2u][i & 3u]);
}

fn load_b4(i: u32) -> vec4<f32> {
    return vec4<f32>(b[i]);
}
