// Mirrors crates/core/src/integrate/rotation.rs: quaternions (x, y, z, w) with the spine the
// body z axis; space-frame angular momentum J; the Richardson scheme of MODEL.md.

// axis_of: u = q e_z q*.
fn axis_of(q: vec4<real>) -> vec3<real> {
    let x = q.x; let y = q.y; let z = q.z; let w = q.w;
    return vec3<real>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y));
}

// omega_from_angular_momentum: w = J / I_perp + (1/I_par - 1/I_perp) (u . J) u.
fn omega_of(j: vec3<real>, u: vec3<real>, inv_par: real, inv_perp: real) -> vec3<real> {
    return j * inv_perp + u * ((inv_par - inv_perp) * dot(u, j));
}

// Quaternion product (0, w) * q.
fn pure_times(w: vec3<real>, q: vec4<real>) -> vec4<real> {
    let qv = q.xyz;
    let v = w * q.w + cross(w, qv);
    return vec4<real>(v, -dot(w, qv));
}

fn qnormalize(n: vec4<real>) -> vec4<real> {
    return n * (1.0 / sqrt(n.x * n.x + n.y * n.y + n.z * n.z + n.w * n.w));
}

// quaternion_euler_step: normalize(q + h (0, w) q).
fn euler_step(q: vec4<real>, w: vec3<real>, h: real) -> vec4<real> {
    return qnormalize(q + pure_times(w, q) * h);
}

// rotate_richardson: q advanced by dt at fixed J (u is the axis of q on entry).
fn rotate_richardson(q: vec4<real>, u: vec3<real>, j: vec3<real>, inv_par: real, inv_perp: real, dt: real) -> vec4<real> {
    let w = omega_of(j, u, inv_par, inv_perp);
    let q_full = euler_step(q, w, 0.5 * dt);
    var q_half = euler_step(q, w, 0.25 * dt);
    let w_half = omega_of(j, axis_of(q_half), inv_par, inv_perp);
    q_half = euler_step(q_half, w_half, 0.25 * dt);
    return qnormalize(q_half * 2.0 - q_full);
}
