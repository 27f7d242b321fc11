// Helpers shared by every kernel of the step. The structs, slot constants and bindings they
// use are generated into the prelude from crates/gpu/src/layout.
//
// Per-particle kernels run on a grid of (workgroups per system, systems): a workgroup never
// holds particles of two systems. Rows are slot-major: slot k of particle i is entry
// k * PARTICLES + i of up_j, lo_ref and (times its record length) of hist and pout, so that the
// threads of a workgroup reading the same slot read neighbouring memory.

// The particle a thread of a per-particle grid works on: its system's first particle plus
// the thread's place in the system; `ok` is false past the system's end.
struct Thread { i: u32, ok: bool, }
fn thread_of(b: u32, group: u32, lane: u32, size: u32) -> Thread {
    let local = group * size + lane;
    return Thread(sysi[b].first + local, local < sysi[b].count);
}

// Slot k of particle i.
fn slot(k: u32, i: u32) -> u32 { return k * PARTICLES + i; }

fn hist_get(q: u32) -> vec3<real> { return vec3<real>(hist_ld(3u * q), hist_ld(3u * q + 1u), hist_ld(3u * q + 2u)); }
fn hist_set(q: u32, v: vec3<real>) { hist_st(3u * q, v.x); hist_st(3u * q + 1u, v.y); hist_st(3u * q + 2u, v.z); }
// The three reals of pair output slot `at` (POUT_FORCE, POUT_LEVER) of upper slot q.
fn pout_get(q: u32, at: u32) -> vec3<real> {
    let e = PAIR_OUT * q + at;
    var v: vec3<real>;
    for (var c = 0u; c < 3u; c++) { v[c] = pout_ld(e + c); }
    return v;
}
fn pout_set(q: u32, at: u32, v: vec3<real>) {
    let e = PAIR_OUT * q + at;
    for (var c = 0u; c < 3u; c++) { pout_st(e + c, v[c]); }
}
// Whether upper slot k of particle i touched at the last force evaluation.
fn touching(k: u32, i: u32) -> bool {
    return ((touch[slot(k / 32u, i)] >> (k % 32u)) & 1u) != 0u;
}
// Position of entry (r, c) of a row-major 3x3 tensor in a record.
fn tensor_entry(r: u32, c: u32) -> u32 { return 3u * r + c; }
