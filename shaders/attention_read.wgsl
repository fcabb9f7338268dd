// Query reading (attention_core.wgsl and reduce_*.wgsl are appended): each of M query tokens
// attends to the T cached context keys and to its own key, never to other queries; key index T stands for the
// query's own key. q, out: [M, heads, D]; k, v: [M, kv_heads, D] (the queries' own); ctx_k,
// ctx_v: [T, kv_heads, D].

struct Params {
    context: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    queries: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> q: array<f32>;
@group(0) @binding(2) var<storage, read> k: array<f32>;
@group(0) @binding(3) var<storage, read> v: array<f32>;
@group(0) @binding(4) var<storage, read> ctx_k: array<f32>;
@group(0) @binding(5) var<storage, read> ctx_v: array<f32>;
@group(0) @binding(6) var<storage, read_write> out: array<f32>;

// c = (query token, kv head, unused).
fn key_ok(c: vec3<u32>, j: u32) -> bool {
    return true;
}

fn key_at(c: vec3<u32>, j: u32, i: u32) -> f32 {
    if (j < p.context) {
        return ctx_k[(j * p.kv_heads + c.y) * p.head_dim + i];
    }
    return k[(c.x * p.kv_heads + c.y) * p.head_dim + i];
}

fn value_at(c: vec3<u32>, j: u32, f: u32) -> f32 {
    if (j < p.context) {
        return ctx_v[(j * p.kv_heads + c.y) * p.head_dim + f];
    }
    return v[(c.x * p.kv_heads + c.y) * p.head_dim + f];
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wg: vec3<u32>, lanes: Lanes) {
    let token = wg.x + wg.z * 65535u;
    let h = wg.y;
    if (token >= p.queries) {
        return;
    }
    let hk = h / (p.heads / p.kv_heads);
    attend(lanes, (token * p.heads + h) * p.head_dim, p.context, vec3<u32>(token, hk, 0u));
}
