// Helpers shared by every kernel of the step. The structs, slot constants and bindings they
// use are generated into the prelude from crates/gpu/src/layout.

fn real3_of(v: vec4<real>) -> vec3<real> { return v.xyz; }
fn hist_get(k: u32) -> vec3<real> { return vec3<real>(hist[3u * k], hist[3u * k + 1u], hist[3u * k + 2u]); }
fn hist_set(k: u32, v: vec3<real>) { hist[3u * k] = v.x; hist[3u * k + 1u] = v.y; hist[3u * k + 2u] = v.z; }
// The three reals of pair output slot `at` (POUT_FORCE, ...) of upper slot k.
fn pout_get(k: u32, at: u32) -> vec3<real> {
    let b = PAIR_OUT * k + at;
    var v: vec3<real>;
    for (var c = 0u; c < 3u; c++) { v[c] = pout[b + c]; }
    return v;
}
fn pout_set(k: u32, at: u32, v: vec3<real>) {
    let b = PAIR_OUT * k + at;
    for (var c = 0u; c < 3u; c++) { pout[b + c] = v[c]; }
}
// Position of entry (r, c) of a row-major 3x3 tensor in a record.
fn tensor_entry(r: u32, c: u32) -> u32 { return 3u * r + c; }
