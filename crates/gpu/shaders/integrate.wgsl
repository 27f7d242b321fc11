// Mirrors Simulation::kick_drift and Simulation::kick of crates/core/src/simulation/motion.rs and
// NeighborList::needs_rebuild of crates/core/src/neighbor/verlet.rs.
//
// A step starts with the first half kick and the drift. When the step before it was not
// recorded and nothing was read since, its end (the sum of the pair forces and the second half
// kick) runs in the same kernel, `gather_kick_drift`: the forces go from the sum to the kicks
// in registers, and the velocities, angular momenta, forces and torques of the step between are
// never stored. Every other step ends with `gather_kick`. The arithmetic is the same either way.

// First half kick of v and J (from v0, j0 with force f and torque t), drift (with the
// peculiar displacement for the list criterion), Lees-Edwards wrap at this step's offset,
// Richardson rotation. Returns the particle's part of the rebuild criterion: the f32 bits of
// its largest squared spine-end displacement, rounded up (0 when it blew up).
fn first_kick_drift(i: u32, b: u32, v0: vec3<real>, j0: vec3<real>, f: vec3<real>, t: vec3<real>) -> u32 {
    let s = sys[b];
    let dt = s.dt;
    let half = 0.5 * dt;
    let sh = shape[i];
    var v = v0;
    var j = j0;
    var r = pos[i].xyz;
    v += f * (half * s.inv_mass);
    j += t * half;
    let dr = v * dt;
    var peculiar = dr;
    peculiar.x -= streaming_velocity(b, r.y) * dt;
    r += dr;
    let d = disp[i].xyz + peculiar;
    disp[i] = vec4<real>(d, 0.0);
    let off = next_offset(b);
    let wr = wrap_image(b, off.offset, r, v);
    pos[i] = vec4<real>(wr.r, 0.0);
    vel[i] = vec4<real>(wr.v, 0.0);
    angm[i] = vec4<real>(j, 0.0);
    // LeesEdwardsBox::count_crossings.
    if (any(wr.k != vec3<i32>(0))) {
        let k = vec3<i32>(wr.k.x - wr.k.y * i32(off.turns), wr.k.y, wr.k.z);
        image[i] = image[i] + vec4<i32>(k, 0);
    }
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
        return 0u;
    }
    // f32 bits of e2 rounded up: their unsigned order is the order of the values.
    let e32 = f32(e2);
    var bits = bitcast<u32>(e32);
    if (real(e32) < e2) { bits += 1u; }
    return bits;
}

var<workgroup> wg_bits: array<u32, WG>;

// The largest criterion bits of a workgroup (all of one system) into the system's flag: one
// atomic per workgroup.
fn max_into_flag(b: u32, lane: u32, bits: u32) {
    wg_bits[lane] = bits;
    workgroupBarrier();
    for (var h = WG / 2u; h > 0u; h /= 2u) {
        if (lane < h) { wg_bits[lane] = max(wg_bits[lane], wg_bits[lane + h]); }
        workgroupBarrier();
    }
    if (lane == 0u && wg_bits[0] != 0u) { atomicMax(&flags[FLAGS * b + FLAG_MAX_E], wg_bits[0]); }
}

// The start of a step after one that ended with `gather_kick`.
@compute @workgroup_size(WG)
fn kick_drift(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = wid.y;
    let th = thread_of(b, wid.x, lid.x, WG);
    var bits = 0u;
    if (th.ok && sysi[b].running != 0u) {
        let i = th.i;
        bits = first_kick_drift(i, b, vel[i].xyz, angm[i].xyz, force[i].xyz, torque[i].xyz);
    }
    max_into_flag(b, lid.x, bits);
}

// The end of the last step (not recorded) and the start of this one.
@compute @workgroup_size(WG)
fn gather_kick_drift(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = wid.y;
    let th = thread_of(b, wid.x, lid.x, WG);
    var bits = 0u;
    if (th.ok && sysi[b].running != 0u) {
        let i = th.i;
        let g = gather_particle(i, b);
        let half = 0.5 * sys[b].dt;
        // The second half kick of the last step (Simulation::kick), then this step's first.
        let v = vel[i].xyz + g.f * (half * sys[b].inv_mass);
        let j = angm[i].xyz + g.t * half;
        bits = first_kick_drift(i, b, v, j, g.f, g.t);
    }
    max_into_flag(b, lid.x, bits);
}

// The end of a step: the pair forces summed, the second half kick, the observation record of
// a recorded step.
@compute @workgroup_size(WG)
fn gather_kick(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = wid.y;
    let th = thread_of(b, wid.x, lid.x, WG);
    if (!th.ok || sysi[b].running == 0u) { return; }
    let i = th.i;
    let g = gather_particle(i, b);
    force[i] = vec4<real>(g.f, 0.0);
    torque[i] = vec4<real>(g.t, 0.0);
    let s = sys[b];
    let half = 0.5 * s.dt;
    let sh = shape[i];
    let v = vel[i].xyz + g.f * (half * s.inv_mass);
    let j = angm[i].xyz + g.t * half;
    vel[i] = vec4<real>(v, 0.0);
    angm[i] = vec4<real>(j, 0.0);
    angv[i] = vec4<real>(omega_of(j, axis[i].xyz, sh.z, sh.w), 0.0);
    if (ctl.record != 0u) {
        obs_part_st(OBS * i + OBS_UNDER, select(real(0.0), real(1.0), g.contacts < 2u));
        observe_particle(i, b);
    }
}

var<workgroup> wg_rebuilt: atomic<u32>;
var<workgroup> wg_groups: atomic<u32>;

// One workgroup for all systems: each system's box advances; whether some unlisted pair may
// now touch (NeighborList::needs_rebuild), and on a rebuild the reference strain path moves to
// now and the system joins the list of rebuilding systems; counts the step. Then the
// workgroups of the rebuild kernels: none when no system rebuilds.
@compute @workgroup_size(SYS_WG)
fn decide(@builtin(local_invocation_id) lid: vec3<u32>) {
    let nb = arrayLength(&sysi);
    for (var b = lid.x; b < nb; b += SYS_WG) {
        if (sysi[b].running == 0u) {
            atomicStore(&flags[FLAGS * b + FLAG_REBUILD], 0u);
            continue;
        }
        advance_box(b);
        let s = sys[b];
        let max_e = real(bitcast<f32>(atomicExchange(&flags[FLAGS * b + FLAG_MAX_E], 0u)));
        let affine = dynr[b].since_build * (s.range + s.skin);
        let rebuild = 2.0 * sqrt(max_e) + affine + dynr[b].slack > s.skin;
        atomicStore(&flags[FLAGS * b + FLAG_REBUILD], select(0u, 1u, rebuild));
        if (rebuild) {
            dynr[b].since_build = 0.0;
            dynr[b].slack = 0.0;
            atomicAdd(&flags[FLAGS * b + FLAG_BUILDS], 1u);
            rebuild_list[atomicAdd(&wg_rebuilt, 1u)] = b;
            atomicMax(&wg_groups, (sysi[b].count + REBUILD_WG - 1u) / REBUILD_WG);
        }
        atomicAdd(&flags[FLAGS * b + FLAG_STEPS], 1u);
    }
    workgroupBarrier();
    if (lid.x == 0u) {
        let n = atomicLoad(&wg_rebuilt);
        let groups = select(0u, atomicLoad(&wg_groups), n > 0u);
        dispatch_args[ARGS_PARTICLES_X] = groups;
        dispatch_args[ARGS_PARTICLES_Y] = n;
        dispatch_args[ARGS_PARTICLES_Z] = 1u;
        dispatch_args[ARGS_SYSTEMS_X] = n;
        dispatch_args[ARGS_SYSTEMS_Y] = 1u;
        dispatch_args[ARGS_SYSTEMS_Z] = 1u;
    }
}
