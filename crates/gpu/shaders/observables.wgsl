// Mirrors crates/core/src/observables: the per-particle parts of the pressure tensor, the
// nematic tensor and the energies, reduced per system on the device in a fixed order.

// The kinetic, nematic and energy parts of particle i's record, and its P(beta_xy) bin, after
// the second kick (run by `gather_kick`).
fn observe_particle(i: u32, b: u32) {
    let o = OBS * i;
    let r = pos[i].xyz;
    let v = vel[i].xyz;
    let u = axis[i].xyz;
    var vp = v;
    vp.x -= streaming_velocity(b, r.y);
    for (var a = 0u; a < 3u; a++) {
        for (var c = 0u; c < 3u; c++) {
            obs_part_st(o + OBS_KIN + tensor_entry(a, c), vp[a] * vp[c]);
            obs_part_st(o + OBS_NEMATIC + tensor_entry(a, c), u[a] * u[c]);
        }
    }
    let m = sys[b].mass;
    obs_part_st(o + OBS_E_TRANS, 0.5 * m * dot(v, v));
    obs_part_st(o + OBS_E_PEC, 0.5 * m * (vp.x * vp.x + v.y * v.y + v.z * v.z));
    let j = angm[i].xyz;
    obs_part_st(o + OBS_E_ROT, 0.5 * dot(j, angv[i].xyz));
    let ok = is_finite3(r) && is_finite3(v) && is_finite3(j);
    obs_part_st(o + OBS_BAD, select(real(1.0), real(0.0), ok));
    // P(beta_xy) bin (observables::beta_xy_histogram), in f32: Vulkan has no f64 atan2.
    var beta_deg: f32 = 90.0;
    if (!(u.x == 0.0 && u.y == 0.0)) {
        beta_deg = degrees(atan2(f32(u.y), f32(u.x)));
        if (beta_deg > 90.0) { beta_deg -= 180.0; } else if (beta_deg <= -90.0) { beta_deg += 180.0; }
    }
    let w = 180.0 / f32(BETA_BINS);
    let kb = u32(clamp(ceil((beta_deg + 90.0) / w), 1.0, f32(BETA_BINS))) - 1u;
    atomicAdd(&beta[BETA_BINS * b + kb], 1u);
}

var<workgroup> red: array<real, RED_WG>;

// One workgroup per system: each thread sums a fixed stride of the system's particles, then a
// tree; the slots the layout reduces by their maximum (OBS_MAX_OVERLAP, OBS_BAD) take it.
@compute @workgroup_size(RED_WG)
fn reduce_observations(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = wid.x;
    let si = sysi[b];
    for (var c = 0u; c < OBS; c++) {
        let is_max = obs_reduced_by_max(c);
        var acc: real = 0.0;
        for (var p = lid.x; p < si.count; p += RED_WG) {
            let x = obs_part_ld(OBS * (si.first + p) + c);
            if (is_max) { acc = max(acc, x); } else { acc += x; }
        }
        red[lid.x] = acc;
        workgroupBarrier();
        for (var h = RED_WG / 2u; h > 0u; h /= 2u) {
            if (lid.x < h) {
                if (is_max) { red[lid.x] = max(red[lid.x], red[lid.x + h]); }
                else { red[lid.x] += red[lid.x + h]; }
            }
            workgroupBarrier();
        }
        if (lid.x == 0u) { obs_sys[OBS * b + c] = red[0]; }
        workgroupBarrier();
    }
}

