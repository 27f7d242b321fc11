// Mirrors crates/core/src/domain/lees_edwards.rs: the sliding-brick box [0, Lx) x [0, Ly) x
// [0, Lz). The image above (y + Ly) is shifted by +offset in x and moves with +gd Ly.

struct MinImage { d: vec3<real>, shift: real, }

// LeesEdwardsBox::streaming_velocity
fn streaming_velocity(b: u32, y: real) -> real {
    return sys[b].shear_rate * (y - 0.5 * sys[b].ly);
}

// LeesEdwardsBox::velocity_jump
fn velocity_jump(b: u32) -> real {
    return sys[b].shear_rate * sys[b].ly;
}

// LeesEdwardsBox::minimum_image: branch vector r_i - r_j' and the y image of j.
fn minimum_image(b: u32, dr: vec3<real>) -> MinImage {
    let s = sys[b];
    var d = dr;
    var shift: real = 0.0;
    if (d.y > 0.5 * s.ly) { shift = 1.0; }
    if (d.y < -0.5 * s.ly) { shift = -1.0; }
    let sh = shift;
    d.y -= sh * s.ly;
    d.x -= sh * dynr[b].offset;
    d.x -= s.lx * round(d.x * s.inv_lx);
    d.z -= s.lz * round(d.z * s.inv_lz);
    return MinImage(d, sh);
}

// wrap_periodic: x into [0, l).
fn wrap_periodic(x: real, l: real) -> real {
    var w: real;
    if (x >= l) { w = x - l; } else if (x < 0.0) { w = x + l; } else { return x; }
    if (w >= 0.0 && w < l) { return w; }
    // Far outside (never in a stable run): floor-based remainder.
    w = x - l * floor(x / l);
    if (w >= l || w < 0.0) { return 0.0; }
    return w;
}

struct Wrapped { r: vec3<real>, v: vec3<real>, k: vec3<i32>, }

// LeesEdwardsBox::wrap_image with the offset `off`: wraps r into the box with the
// Lees-Edwards shift of x and v_x, returning the box lengths subtracted per axis (x without
// the offset shifts; LeesEdwardsBox::count_crossings turns them into image counts).
fn wrap_image(b: u32, off: real, r0: vec3<real>, v0: vec3<real>) -> Wrapped {
    let s = sys[b];
    if (r0.x >= 0.0 && r0.x < s.lx && r0.y >= 0.0 && r0.y < s.ly && r0.z >= 0.0 && r0.z < s.lz) {
        return Wrapped(r0, v0, vec3<i32>(0));
    }
    var r = r0;
    var v = v0;
    let jump = velocity_jump(b);
    for (var it = 0; it < 4; it++) {
        var n: real;
        if (r.y >= s.ly) { n = 1.0; } else if (r.y < 0.0) { n = -1.0; } else { break; }
        r.y -= n * s.ly;
        r.x -= n * off;
        v.x -= n * jump;
    }
    if (!(r.y >= 0.0 && r.y < s.ly) && real_is_finite(r.y)) {
        let n = floor(r.y / s.ly);
        r.y -= n * s.ly;
        r.x -= n * off;
        v.x -= n * jump;
        if (r.y >= s.ly) { r.y = 0.0; }
    }
    r.x = wrap_periodic(r.x, s.lx);
    r.z = wrap_periodic(r.z, s.lz);
    let ny = round((r0.y - r.y) * s.inv_ly);
    let nx = round((r0.x - ny * off - r.x) * s.inv_lx);
    let nz = round((r0.z - r.z) * s.inv_lz);
    return Wrapped(r, v, vec3<i32>(i32(nx), i32(ny), i32(nz)));
}

// x coordinate shifted by +-offset and wrapped (an image across the sheared boundary).
fn wrap_x(b: u32, x: real) -> real {
    let lx = sys[b].lx;
    var w = x;
    if (w >= lx) { w -= lx; }
    if (w < 0.0) { w += lx; }
    return w;
}

struct Offset { offset: real, turns: real, }

// LeesEdwardsBox::advance: the offset after this step, from the offset of the last one, and
// its whole turns. The first kernel of a step (which wraps the drifted positions) and `decide`
// (which stores it) compute the same value.
fn next_offset(b: u32) -> Offset {
    let s = sys[b];
    var o0: real;
    var turns: real;
    if (OFFSET_FROM_BASE) {
        // f32: increments far below the offset's ulp would vanish from a running sum; count
        // them from the exact offset the host wrote at the start of the submission instead.
        let k = atomicLoad(&flags[FLAGS * b + FLAG_BASE_STEPS]) + 1u;
        o0 = dynr[b].offset_base + real(k) * s.shift_per_step;
        turns = dynr[b].turns_base;
    } else {
        // f64: exactly the core's arithmetic (LeesEdwardsBox::advance).
        o0 = dynr[b].offset + s.shift_per_step;
        turns = dynr[b].turns;
    }
    var o = o0;
    if (OFFSET_FROM_BASE) {
        o -= s.lx * floor(o * s.inv_lx);
    } else if (o >= s.lx) { o -= s.lx; } else if (o < 0.0) { o += s.lx; }
    if (o >= s.lx || o < 0.0) { o = 0.0; }
    // The whole box lengths the wrap took off.
    turns += round((o0 - o) * s.inv_lx);
    return Offset(o, turns);
}

// One step of the box of system b (run by `decide` once the step's drift is done): the offset,
// the strain path since the last build; a recorded step starts its P(beta_xy) counts afresh.
fn advance_box(b: u32) {
    let o = next_offset(b);
    if (OFFSET_FROM_BASE) { atomicAdd(&flags[FLAGS * b + FLAG_BASE_STEPS], 1u); }
    dynr[b].offset = o.offset;
    dynr[b].turns = o.turns;
    dynr[b].since_build += sys[b].dgamma_abs;
    if (ctl.record != 0u) {
        for (var k = 0u; k < BETA_BINS; k++) { atomicStore(&beta[BETA_BINS * b + k], 0u); }
    }
}
