// Causal grouped-query attention with a key mask (attention_core.wgsl and reduce_*.wgsl are
// appended): one workgroup per (query token, head). q, out: [B*T, heads, D]; k, v:
// [B*T, kv_heads, D]; key_valid: [B*T] (1 = valid). A query sees keys s <= t of its own sequence.

struct Params {
    seq: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    tokens: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> q: array<f32>;
@group(0) @binding(2) var<storage, read> k: array<f32>;
@group(0) @binding(3) var<storage, read> v: array<f32>;
@group(0) @binding(4) var<storage, read> key_valid: array<u32>;
@group(0) @binding(5) var<storage, read_write> out: array<f32>;

// c = (first token of the sequence, kv head, unused).
fn key_ok(c: vec3<u32>, j: u32) -> bool {
    return key_valid[c.x + j] != 0u;
}

fn key_at(c: vec3<u32>, j: u32, i: u32) -> f32 {
    return k[((c.x + j) * p.kv_heads + c.y) * p.head_dim + i];
}

fn value_at(c: vec3<u32>, j: u32, f: u32) -> f32 {
    return v[((c.x + j) * p.kv_heads + c.y) * p.head_dim + f];
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wg: vec3<u32>, lanes: Lanes) {
    let token = wg.x + wg.z * 65535u;
    let h = wg.y;
    if (token >= p.tokens) {
        return;
    }
    let t = token % p.seq;
    let hk = h / (p.heads / p.kv_heads);
    attend(lanes, (token * p.heads + h) * p.head_dim, t, vec3<u32>(token - t, hk, 0u));
}
