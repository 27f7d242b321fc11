// Test kernel: the geometry and the contact law of one pair per invocation, on inputs given
// as plain arrays (the CPU twin is spherocyl_core::contact::contact_force). The records'
// slots (PROBE_IN_*, PROBE_OUT_*) and the bindings are generated from
// crates/gpu/src/layout.

fn pin3(b: u32) -> vec3<real> {
    var v: vec3<real>;
    for (var c = 0u; c < 3u; c++) { v[c] = probe_in[b + c]; }
    return v;
}
fn pout3(b: u32, v: vec3<real>) {
    for (var c = 0u; c < 3u; c++) { probe_out[b + c] = v[c]; }
}

@compute @workgroup_size(WG)
fn probe_pairs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (p >= arrayLength(&probe_in) / PROBE_IN) { return; }
    let a = PROBE_IN * p;
    let k = Kinematics(pin3(a + PROBE_IN_BRANCH), pin3(a + PROBE_IN_DV), pin3(a + PROBE_IN_U_I),
                       pin3(a + PROBE_IN_U_J), pin3(a + PROBE_IN_W_I), pin3(a + PROBE_IN_W_J),
                       probe_in[a + PROBE_IN_H_I], probe_in[a + PROBE_IN_H_J],
                       probe_in[a + PROBE_IN_RAD_I], probe_in[a + PROBE_IN_RAD_J]);
    let xi = pin3(a + PROBE_IN_XI);
    let law = Law(probe_in[a + PROBE_IN_K_N], probe_in[a + PROBE_IN_C_N], probe_in[a + PROBE_IN_K_T],
                  probe_in[a + PROBE_IN_C_T], probe_in[a + PROBE_IN_MU], probe_in[a + PROBE_IN_DT]);
    let st = closest_points(k.branch, k.u_i, k.h_i, k.u_j, k.h_j);
    let out = contact_force_at(k, st.x, st.y, law, xi);
    let o = PROBE_OUT * p;
    probe_out[o + PROBE_OUT_S] = st.x;
    probe_out[o + PROBE_OUT_T] = st.y;
    probe_out[o + PROBE_OUT_TOUCHING] = select(real(0.0), real(1.0), out.touching);
    probe_out[o + PROBE_OUT_SLIDING] = select(real(0.0), real(1.0), out.sliding);
    probe_out[o + PROBE_OUT_OVERLAP] = out.overlap;
    pout3(o + PROBE_OUT_NORMAL, out.normal);
    pout3(o + PROBE_OUT_LEVER_I, out.lever_i);
    pout3(o + PROBE_OUT_F_N, out.f_n);
    pout3(o + PROBE_OUT_F_T, out.f_t);
    pout3(o + PROBE_OUT_XI, out.xi);
    probe_out[o + PROBE_OUT_FINITE] = select(real(0.0), real(1.0), is_finite3(k.branch));
}
