// Mirrors the force pass of crates/core/src/simulation/forces.rs (Simulation::compute_forces):
// the contact law over every listed pair by its lower-index owner i, which sums its own share
// (force and torque) over its upper row in partner order and stores for each touching pair
// only the partner's (the force and the torque on j); then each particle adds its lower pairs
// in partner order and its upper share last. The core adds them one by one in pair order, lower
// pairs first, within each block of 1024 particles, and a particle's pairs with owners in
// earlier blocks last, summed apart: where a particle has touching pairs on both sides, the two
// sums round apart.
//
// A pair that stays apart stores nothing: its touching bit says so, and its history is already
// zero.

fn law_of(b: u32) -> Law {
    let s = sys[b];
    return Law(s.k_n, s.c_n, s.k_t, s.c_t, s.mu, select(0.0, s.dt, ctl.history_on != 0u));
}

fn rebuilding(b: u32) -> bool { return atomicLoad(&flags[FLAGS * b + FLAG_REBUILD]) != 0u; }

@compute @workgroup_size(WG)
fn pair_forces(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = wid.y;
    let th = thread_of(b, wid.x, lid.x, WG);
    if (!th.ok || sysi[b].running == 0u) { return; }
    let i = th.i;
    if (rebuilding(b)) { lower_row(i, b); }
    let law = law_of(b);
    let spheres = sysi[b].spheres != 0u;
    let jump = velocity_jump(b);
    let ri = pos[i].xyz;
    let vi = vel[i].xyz;
    let ui = axis[i].xyz;
    let wi = angv[i].xyz;
    let shi = shape[i];
    let record = ctl.record != 0u;
    var ctens = mat3x3<real>(vec3<real>(0.0), vec3<real>(0.0), vec3<real>(0.0));
    var fabric = mat3x3<real>(vec3<real>(0.0), vec3<real>(0.0), vec3<real>(0.0));
    var ncont: real = 0.0;
    var nside: real = 0.0;
    var nend: real = 0.0;
    var nslide: real = 0.0;
    var e_n: real = 0.0;
    var e_t: real = 0.0;
    var max_ov: real = 0.0;
    var f_up = vec3<real>(0.0);
    var t_up = vec3<real>(0.0);
    let nu = rown[ROW_SLOTS * i + ROW_UP];
    for (var w = 0u; w < TOUCH_WORDS; w++) {
        let before = touch[slot(w, i)];
        var now = 0u;
        for (var k = 32u * w; k < min(nu, 32u * w + 32u); k++) {
            let q = slot(k, i);
            let bit = 1u << (k % 32u);
            let j = up_j_ld(q);
            let shj = shape[j];
            let mi = minimum_image(b, ri - pos[j].xyz);
            let d = mi.d;
            let uj = axis[j].xyz;
            var st = vec2<real>(0.0);
            if (!spheres) { st = closest_points(d, ui, shi.x, uj, shj.x); }
            // The CPU force pass's overlap test (`pair_pass` in simulation/forces.rs), then the
            // law's own.
            let sep = d + ui * st.x - uj * st.y;
            let reach = shi.y + shj.y;
            var out: ContactOut;
            out.touching = false;
            if (dot(sep, sep) < reach * reach) {
                let kin = Kinematics(d, vi - vel[j].xyz - vec3<real>(mi.shift * jump, 0.0, 0.0), ui, uj, wi,
                                     angv[j].xyz, shi.x, shj.x, shi.y, shj.y);
                out = contact_force_at(kin, st.x, st.y, law, hist_get(q));
            }
            if (!out.touching) {
                // Forgotten history; nothing to store when it was forgotten already.
                if ((before & bit) != 0u) { hist_set(q, vec3<real>(0.0)); }
                continue;
            }
            now |= bit;
            hist_set(q, out.xi);
            let f = out.f_n + out.f_t;
            f_up += f;
            t_up += cross(out.lever_i, f);
            pout_set(q, POUT_FORCE, f);
            pout_set(q, POUT_TORQUE_J, cross(out.lever_i + d, -f));
            if (record) {
                ctens += mat3x3<real>(d * f.x, d * f.y, d * f.z);
                let n = out.normal;
                fabric += mat3x3<real>(n * n.x, n * n.y, n * n.z);
                ncont += 1.0;
                if (is_side_contact(st.x, shi.x)) { nside += 1.0; } else { nend += 1.0; }
                if (is_side_contact(st.y, shj.x)) { nside += 1.0; } else { nend += 1.0; }
                if (out.sliding) { nslide += 1.0; }
                e_n += 0.5 * law.k_n * out.overlap * out.overlap;
                e_t += 0.5 * law.k_t * dot(out.xi, out.xi);
                max_ov = max(max_ov, out.overlap / (2.0 * min(shi.y, shj.y)));
            }
        }
        if (now != before) { touch[slot(w, i)] = now; }
    }
    force[i] = vec4<real>(f_up, 0.0);
    torque[i] = vec4<real>(t_up, 0.0);
    if (record) {
        let o = OBS * i;
        // Row-major d f^T and n n^T: column c of ctens is d f_c, so entry (r, c) = ctens[c][r].
        for (var r = 0u; r < 3u; r++) {
            for (var c = 0u; c < 3u; c++) {
                obs_part_st(o + OBS_CONTACT + tensor_entry(r, c), ctens[c][r]);
                obs_part_st(o + OBS_FABRIC + tensor_entry(r, c), fabric[c][r]);
            }
        }
        obs_part_st(o + OBS_CONTACTS, ncont);
        obs_part_st(o + OBS_SIDE, nside);
        obs_part_st(o + OBS_END, nend);
        obs_part_st(o + OBS_SLIDING, nslide);
        obs_part_st(o + OBS_E_NORMAL, e_n);
        obs_part_st(o + OBS_E_TANG, e_t);
        obs_part_st(o + OBS_MAX_OVERLAP, max_ov);
    }
}

struct Gathered { f: vec3<real>, t: vec3<real>, contacts: u32, }

// The force and torque on particle i: its lower pairs (j, i), j < i, in partner order, then its
// share of its upper row, which `pair_forces` left in force[i] and torque[i].
fn gather_particle(i: u32, b: u32) -> Gathered {
    var f = vec3<real>(0.0);
    var t = vec3<real>(0.0);
    var z = 0u;
    let nl = rown[ROW_SLOTS * i + ROW_LO];
    for (var k = 0u; k < nl; k++) {
        let q = lo_ref_ld(slot(k, i));
        if (q == NO_SLOT) { continue; }
        let kq = q / PARTICLES;
        if (!touching(kq, q - kq * PARTICLES)) { continue; }
        f += -pout_get(q, POUT_FORCE);
        t += pout_get(q, POUT_TORQUE_J);
        z += 1u;
    }
    f += force[i].xyz;
    t += torque[i].xyz;
    for (var w = 0u; w < TOUCH_WORDS; w++) { z += countOneBits(touch[slot(w, i)]); }
    return Gathered(f, t, z);
}
