// Test kernel: the geometry and the contact law of one pair per invocation, on inputs given
// as plain arrays (the CPU twin is spherocyl_core::contact::contact_force).
// Input per pair (PROBE_IN reals): branch (3), dv (3), u_i (3), u_j (3), w_i (3), w_j (3),
// h_i, h_j, rad_i, rad_j, xi (3), law k_n, c_n, k_t, c_t, mu, dt.
// Output per pair (PROBE_OUT reals): s, t, touching, sliding, overlap, normal (3), lever_i (3),
// f_n (3), f_t (3), xi (3).

const PROBE_IN: u32 = 31u;
const PROBE_OUT: u32 = 23u;

@group(0) @binding(0) var<storage, read> probe_in: array<real>;
@group(0) @binding(1) var<storage, read_write> probe_out: array<real>;

fn pin3(b: u32) -> vec3<real> { return vec3<real>(probe_in[b], probe_in[b + 1u], probe_in[b + 2u]); }
fn pout3(b: u32, v: vec3<real>) { probe_out[b] = v.x; probe_out[b + 1u] = v.y; probe_out[b + 2u] = v.z; }

@compute @workgroup_size(64)
fn probe_pairs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = gid.x;
    if (p >= arrayLength(&probe_in) / PROBE_IN) { return; }
    let a = PROBE_IN * p;
    let k = Kinematics(pin3(a), pin3(a + 3u), pin3(a + 6u), pin3(a + 9u), pin3(a + 12u), pin3(a + 15u),
                       probe_in[a + 18u], probe_in[a + 19u], probe_in[a + 20u], probe_in[a + 21u]);
    let xi = pin3(a + 22u);
    let law = Law(probe_in[a + 25u], probe_in[a + 26u], probe_in[a + 27u], probe_in[a + 28u],
                  probe_in[a + 29u], probe_in[a + 30u]);
    let st = closest_points(k.branch, k.u_i, k.h_i, k.u_j, k.h_j);
    let out = contact_force_at(k, st.x, st.y, law, xi);
    let o = PROBE_OUT * p;
    probe_out[o] = st.x;
    probe_out[o + 1u] = st.y;
    probe_out[o + 2u] = select(real(0.0), real(1.0), out.touching);
    probe_out[o + 3u] = select(real(0.0), real(1.0), out.sliding);
    probe_out[o + 4u] = out.overlap;
    pout3(o + 5u, out.normal);
    pout3(o + 8u, out.lever_i);
    pout3(o + 11u, out.f_n);
    pout3(o + 14u, out.f_t);
    pout3(o + 17u, out.xi);
}
