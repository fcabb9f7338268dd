// Workgroup reductions through workgroup memory: the build of reduce_subgroup.wgsl's functions
// for adapters without subgroup operations (see there).

struct Lanes {
    @builtin(local_invocation_index) lid: u32,
}

var<workgroup> red: array<f32, RED>;

// The sum (or max) over each aligned run of `run` consecutive invocations, by halving.
fn run_sum(l: Lanes, x: f32, run: u32) -> f32 {
    red[l.lid] = x;
    workgroupBarrier();
    for (var s = run / 2u; s > 0u; s >>= 1u) {
        if (l.lid % run < s) {
            red[l.lid] += red[l.lid + s];
        }
        workgroupBarrier();
    }
    let t = red[l.lid / run * run];
    workgroupBarrier();
    return t;
}

fn run_max(l: Lanes, x: f32, run: u32) -> f32 {
    red[l.lid] = x;
    workgroupBarrier();
    for (var s = run / 2u; s > 0u; s >>= 1u) {
        if (l.lid % run < s) {
            red[l.lid] = max(red[l.lid], red[l.lid + s]);
        }
        workgroupBarrier();
    }
    let t = red[l.lid / run * run];
    workgroupBarrier();
    return t;
}
