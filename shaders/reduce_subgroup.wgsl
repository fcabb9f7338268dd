// Workgroup reductions with subgroup operations, appended to a kernel that declares
// `const RED: u32` (its workgroup size, a power of two) and takes `Lanes` as an entry-point
// argument. reduce_workgroup.wgsl defines the same functions without subgroups; the host picks
// one build per adapter (`Reducing` in backend/gpu/device.rs).
//
// Assumes invocations form subgroups in order of their local index (lane = index mod size), as
// every driver this was run on does; the GPU op tests check the results on each adapter.
// (naga takes subgroup builtins without an `enable` directive.)

struct Lanes {
    @builtin(local_invocation_index) lid: u32,
    @builtin(subgroup_size) size: u32,
}

var<workgroup> red: array<f32, RED>;

// The sum (or max) over each aligned run of `run` consecutive invocations (a power of two
// dividing RED), returned to all of them. Every invocation of the workgroup must call it.
fn run_sum(l: Lanes, x: f32, run: u32) -> f32 {
    let w = min(run, l.size);
    var v = x;
    for (var o = w / 2u; o > 0u; o >>= 1u) {
        v += subgroupShuffleXor(v, o);
    }
    red[l.lid] = v;
    workgroupBarrier();
    // One partial per subgroup of the run (one in all where subgroups are as long as runs).
    let first = l.lid / run * run;
    var t = 0.0;
    for (var i = first; i < first + run; i += w) {
        t += red[i];
    }
    workgroupBarrier();
    return t;
}

fn run_max(l: Lanes, x: f32, run: u32) -> f32 {
    let w = min(run, l.size);
    var v = x;
    for (var o = w / 2u; o > 0u; o >>= 1u) {
        v = max(v, subgroupShuffleXor(v, o));
    }
    red[l.lid] = v;
    workgroupBarrier();
    let first = l.lid / run * run;
    var t = v;
    for (var i = first; i < first + run; i += w) {
        t = max(t, red[i]);
    }
    workgroupBarrier();
    return t;
}
