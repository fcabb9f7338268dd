// Sort-and-segment voxel fusion: the points of segment s (one voxel) are
// order[offsets[s] .. offsets[s + 1]]; out[s, e] = the sum of their feature e, added in that
// order, so the result is deterministic and the same as the CPU's. One thread per (segment,
// feature); WGSL needs no float atomics this way.

struct Params {
    segments: u32,
    d_f: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> features: array<f32>;
@group(0) @binding(2) var<storage, read> order: array<u32>;
@group(0) @binding(3) var<storage, read> offsets: array<u32>;
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.segments * p.d_f) {
        return;
    }
    let s = i / p.d_f;
    let e = i % p.d_f;
    var acc = 0.0;
    for (var j = offsets[s]; j < offsets[s + 1u]; j++) {
        acc += features[order[j] * p.d_f + e];
    }
    out[i] = acc;
}
