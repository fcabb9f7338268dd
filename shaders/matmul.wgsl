// f32 weights for matmul_core.wgsl, which is appended to this file. Buffers are whole vec4s.

@group(0) @binding(2) var<storage, read> b: array<vec4<f32>>;

fn load_b(i: u32) -> f32 {
    return b[i >> 2u][i & 3u];
}

fn load_b4(i: u32) -> vec4<f32> {
    return b[i];
}
