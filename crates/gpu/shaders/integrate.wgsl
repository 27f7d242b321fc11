// Mirrors Simulation::kick_drift and Simulation::kick of crates/core/src/simulation/motion.rs and
// NeighborList::needs_rebuild of crates/core/src/neighbor/verlet.rs.

fn particle_count() -> u32 { return arrayLength(&shape); }

// First half kick of v and J, drift (with the peculiar displacement for the list criterion),
// Lees-Edwards wrap, Richardson rotation; then this particle's part of the rebuild criterion.
@compute @workgroup_size(WG)
fn kick_drift(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= particle_count()) { return; }
    let b = psys[i];
    if (sysi[b].running == 0u) { return; }
    let s = sys[b];
    let dt = s.dt;
    let half = 0.5 * dt;
    let sh = shape[i];
    var v = vel[i].xyz;
    var j = angm[i].xyz;
    var r = pos[i].xyz;
    v += force[i].xyz * (half * s.inv_mass);
    j += torque[i].xyz * half;
    let dr = v * dt;
    var peculiar = dr;
    peculiar.x -= streaming_velocity(b, r.y) * dt;
    r += dr;
    let d = disp[i].xyz + peculiar;
    disp[i] = vec4<real>(d, 0.0);
    let wr = wrap_image(b, r, v);
    pos[i] = vec4<real>(wr.r, 0.0);
    vel[i] = vec4<real>(wr.v, 0.0);
    angm[i] = vec4<real>(j, 0.0);
    if (any(wr.k != vec3<i32>(0))) { image[i] = image[i] + vec4<i32>(wr.k, 0); }
    var u = axis[i].xyz;
    if (sysi[b].spheres != 0u) {
        angv[i] = vec4<real>(j * sh.w, 0.0);
    } else {
        let q = rotate_richardson(quat[i], u, j, sh.z, sh.w, dt);
        quat[i] = q;
        u = axis_of(q);
        axis[i] = vec4<real>(u, 0.0);
        angv[i] = vec4<real>(omega_of(j, u, sh.z, sh.w), 0.0);
    }
    // needs_rebuild: largest peculiar displacement of a spine end.
    let tip = (u - refax[i].xyz) * sh.x;
    let e2 = max(dot(d + tip, d + tip), dot(d - tip, d - tip));
    if (!real_is_finite(e2) || !is_finite3(wr.r) || !is_finite3(wr.v) || !is_finite3(j) || !is_finite3(u)) {
        // The first step met (the slot starts at u32::MAX for none).
        atomicMin(&flags[FLAGS * b + FLAG_BAD], atomicLoad(&flags[FLAGS * b + FLAG_STEPS]) + 1u);
        return;
    }
    // f32 bits of e2 rounded up: their unsigned order is the order of the values.
    let e32 = f32(e2);
    var bits = bitcast<u32>(e32);
    if (real(e32) < e2) { bits += 1u; }
    atomicMax(&flags[FLAGS * b + FLAG_MAX_E], bits);
}

// Per system: whether some unlisted pair may now touch (NeighborList::needs_rebuild); on a
// rebuild the reference strain path moves to now. Also counts the step.
@compute @workgroup_size(SYS_WG)
fn decide(@builtin(global_invocation_id) gid: vec3<u32>) {
    let b = gid.x;
    if (b >= arrayLength(&sysi)) { return; }
    if (sysi[b].running == 0u) {
        atomicStore(&flags[FLAGS * b + FLAG_REBUILD], 0u);
        return;
    }
    let s = sys[b];
    let max_e = real(bitcast<f32>(atomicExchange(&flags[FLAGS * b + FLAG_MAX_E], 0u)));
    let affine = dynr[b].since_build * (s.range + s.skin);
    let rebuild = 2.0 * sqrt(max_e) + affine + dynr[b].slack > s.skin;
    atomicStore(&flags[FLAGS * b + FLAG_REBUILD], select(0u, 1u, rebuild));
    if (rebuild) {
        dynr[b].since_build = 0.0;
        dynr[b].slack = 0.0;
        atomicAdd(&flags[FLAGS * b + FLAG_BUILDS], 1u);
    }
    atomicAdd(&flags[FLAGS * b + FLAG_STEPS], 1u);
}

// Second half kick and the angular velocity of the new J (run by `gather_kick`, right after
// the particle's forces are summed).
fn kick_particle(i: u32, b: u32) {
    let s = sys[b];
    let half = 0.5 * s.dt;
    let sh = shape[i];
    let v = vel[i].xyz + force[i].xyz * (half * s.inv_mass);
    let j = angm[i].xyz + torque[i].xyz * half;
    vel[i] = vec4<real>(v, 0.0);
    angm[i] = vec4<real>(j, 0.0);
    angv[i] = vec4<real>(omega_of(j, axis[i].xyz, sh.z, sh.w), 0.0);
}
