// Mirrors crates/core/src/geometry/segment_segment.rs: spine parameters (s, t) of the closest
// points c1 + s u1 and c2 + t u2 of two segments of half-lengths h1, h2, from d = c1 - c2.
// Parallel spines (1 - (u1.u2)^2 <= PARALLEL_SIN2_TOLERANCE) take the midpoint of the overlap
// of the projections, so that side-by-side contacts carry no spurious torque.

fn closest_points(d: vec3<real>, u1: vec3<real>, h1: real, u2: vec3<real>, h2: real) -> vec2<real> {
    let b = u1.x * u2.x + u1.y * u2.y + u1.z * u2.z;
    let c = u1.x * d.x + u1.y * d.y + u1.z * d.z;
    let f = u2.x * d.x + u2.y * d.y + u2.z * d.z;
    let denom = 1.0 - b * b;
    if (denom <= PARALLEL_SIN2_TOLERANCE) {
        let half = abs(b * h2);
        let lo = max(-c - half, -h1);
        let hi = min(-c + half, h1);
        var s_par: real;
        if (lo <= hi) { s_par = 0.5 * (lo + hi); } else { s_par = min(max(-c, -h1), h1); }
        let t_par = min(max(b * s_par + f, -h2), h2);
        return vec2<real>(s_par, t_par);
    }
    let s0 = min(max((b * f - c) / denom, -h1), h1);
    let t_free = b * s0 + f;
    let t_gen = min(max(t_free, -h2), h2);
    var s_gen = s0;
    if (t_gen != t_free) { s_gen = min(max(b * t_gen - c, -h1), h1); }
    return vec2<real>(s_gen, t_gen);
}

// distance_segment_segment_rel
fn segment_distance(d: vec3<real>, u1: vec3<real>, h1: real, u2: vec3<real>, h2: real) -> real {
    let st = closest_points(d, u1, h1, u2, h2);
    return length(d + st.x * u1 - st.y * u2);
}
