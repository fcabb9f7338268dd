// x = f(x) in place over n values, one entry point per function: SiLU (the waypoint coder's MLPs)
// and the GELUs of the encoders' MLPs (cpu::activation::Gelu), tanh and erf as the CPU computes
// them (tanh through exp, erf by Abramowitz and Stegun 7.1.26).

struct Params {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read_write> x: array<f32>;

fn index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 256u;
}

fn tanh_exp(y: f32) -> f32 {
    // Clamped: WGSL lets an implementation assume exp never overflows; tanh is 1 in f32 there.
    let c = clamp(y, -15.0, 15.0);
    return 1.0 - 2.0 / (exp(2.0 * c) + 1.0);
}

fn erf_as(x: f32) -> f32 {
    let a = abs(x);
    let t = 1.0 / (1.0 + 0.3275911 * a);
    let poly = ((((1.0614054 * t - 1.4531521) * t + 1.4214138) * t - 0.28449674) * t + 0.2548296) * t;
    let e = 1.0 - poly * exp(-a * a);
    return select(e, -e, x < 0.0);
}

@compute @workgroup_size(256)
fn silu(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = index(gid, nwg);
    if (i < p.n) {
        let v = x[i];
        x[i] = v / (1.0 + exp(-v));
    }
}

@compute @workgroup_size(256)
fn gelu_tanh(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = index(gid, nwg);
    if (i < p.n) {
        let v = x[i];
        x[i] = 0.5 * v * (1.0 + tanh_exp(0.7978846 * (v + 0.044715 * v * v * v)));
    }
}

@compute @workgroup_size(256)
fn gelu_erf(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = index(gid, nwg);
    if (i < p.n) {
        let v = x[i];
        x[i] = 0.5 * v * (1.0 + erf_as(v * 0.70710678));
    }
}

@compute @workgroup_size(256)
fn quick_gelu(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = index(gid, nwg);
    if (i < p.n) {
        let v = x[i];
        x[i] = v / (1.0 + exp(-1.702 * v));
    }
}
