// Mirrors crates/core/src/contact/force_law.rs: the linear visco-elastic law with a
// tangential history spring and Coulomb friction (MODEL.md "Contacts").

struct Kinematics {
    branch: vec3<real>,   // r_i - r_j (minimum image)
    dv: vec3<real>,       // v_i - v_j including the Lees-Edwards jump of j's image
    u_i: vec3<real>, u_j: vec3<real>,
    w_i: vec3<real>, w_j: vec3<real>,
    h_i: real, h_j: real, rad_i: real, rad_j: real,
}

struct Law { k_n: real, c_n: real, k_t: real, c_t: real, mu: real, dt: real, }

struct ContactOut {
    touching: bool,
    sliding: bool,
    normal: vec3<real>,
    overlap: real,
    lever_i: vec3<real>,
    f_n: vec3<real>,
    f_t: vec3<real>,
    xi: vec3<real>,
}

// contact_force_at: the law for one pair with closest-point parameters (s, t), updating the
// history xi (returned in the output; zero when the pair does not touch).
fn contact_force_at(k: Kinematics, s: real, t: real, law: Law, xi_in: vec3<real>) -> ContactOut {
    var out: ContactOut;
    out.touching = false;
    out.sliding = false;
    out.xi = vec3<real>(0.0);
    // contact_law_lanes (contact/force_law.rs), normal part
    var p_j: vec3<real>;
    var sep: vec3<real>;
    if (k.h_i == 0.0 && k.h_j == 0.0) {
        p_j = -k.branch;
        sep = k.branch;
    } else {
        p_j = k.u_j * t - k.branch;
        sep = k.u_i * s - p_j;
    }
    let r2 = dot(sep, sep);
    let reach = k.rad_i + k.rad_j;
    if (r2 >= reach * reach) { return out; }
    let r = sqrt(r2);
    var normal: vec3<real>;
    if (r > 0.0) {
        normal = sep * (1.0 / r);
    } else {
        let bn = length(k.branch);
        if (bn > 0.0) { normal = k.branch / bn; } else { normal = vec3<real>(1.0, 0.0, 0.0); }
    }
    let overlap = reach - r;
    let contact = p_j + normal * (k.rad_j - 0.5 * overlap);
    let lever_i = contact;
    let lever_j = contact + k.branch;
    let v_rel = k.dv + cross(k.w_i, lever_i) - cross(k.w_j, lever_j);
    let vn = dot(v_rel, normal);
    let v_t = v_rel - normal * vn;
    let normal_force = law.k_n * overlap - law.c_n * vn;
    let f_n = normal * normal_force;
    out.touching = true;
    out.normal = normal;
    out.overlap = overlap;
    out.lever_i = lever_i;
    out.f_n = f_n;
    out.f_t = vec3<real>(0.0);
    if (law.mu == 0.0) { return out; }
    // contact_law_lanes, the history rotated and loaded
    var xi = xi_in;
    let len2 = dot(xi, xi);
    if (len2 > 0.0) {
        let proj = xi - normal * dot(xi, normal);
        let p2 = dot(proj, proj);
        if (p2 > 0.0) { xi = proj * sqrt(len2 / p2); } else { xi = vec3<real>(0.0); }
    }
    xi += v_t * law.dt;
    // contact_law_lanes, the tangential force and the Coulomb truncation
    var f_t = -(xi * law.k_t);
    if (law.c_t != 0.0) { f_t -= v_t * law.c_t; }
    let ft2 = dot(f_t, f_t);
    let limit2 = law.mu * law.mu * (normal_force * normal_force);
    if (ft2 > limit2) {
        f_t *= sqrt(limit2 / ft2);
        xi = f_t * (-1.0 / law.k_t);
        out.sliding = law.mu > 0.0;
    }
    out.f_t = f_t;
    out.xi = xi;
    return out;
}

fn is_side_contact(s: real, h: real) -> bool { return s > -h && s < h; }
