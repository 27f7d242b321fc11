// Buffers shared by every kernel of the step (one bind group for the whole ensemble).
// Per-particle vectors are vec4 with the last lane unused, except `quat`, which holds a
// quaternion as (x, y, z, w) = (imaginary part, scalar part), as nalgebra stores it.

// Per-system constants (host struct `SystemReal`, every field a `real`).
struct System {
    lx: real, ly: real, lz: real,
    inv_lx: real, inv_ly: real, inv_lz: real,
    // Shear rate gd, the offset increment gd Ly dt of one step and |gd| dt.
    shear_rate: real, shift_per_step: real, dgamma_abs: real,
    // Time step, m, 1/m.
    dt: real, mass: real, inv_mass: real,
    // Contact law (crate::contact::ContactLaw).
    k_n: real, c_n: real, k_t: real, c_t: real, mu: real,
    // Verlet skin and interaction range 2 h_max + 2 r_max + skin; cell widths.
    skin: real, range: real,
    cell_wx: real, cell_wy: real, cell_wz: real,
    volume: real, pad0: real,
}

// Per-system indices (host struct `SystemIndex`).
struct SystemIndex {
    first: u32, count: u32,
    cell_first: u32, nx: u32, ny: u32, nz: u32,
    // 1 when every spine of the system has zero length (AR = 0).
    spheres: u32,
    // 0 for a system that no longer advances (its run is over).
    running: u32,
}

// Lees-Edwards state of each system that the step changes (host struct `SystemDyn`): the
// offset; in f32, the exact offset at the start of the submission (`offset_base`, written by
// the host, which keeps the offset in f64); the strain path since the last list build (the
// rebuild criterion's affine term: a difference of two absolute strain paths would stop
// growing in f32); the scaling slack.
struct SystemDyn {
    offset: real, offset_base: real, since_build: real, slack: real,
}

// Slots of `flags`, per system.
const FLAG_MAX_E: u32 = 0u;     // f32 bits of the largest squared displacement (rounded up)
const FLAG_REBUILD: u32 = 1u;   // 1 while this step rebuilds the list
const FLAG_BAD: u32 = 2u;       // step of the first non-finite position, u32::MAX when none
const FLAG_OVERFLOW: u32 = 3u;  // largest neighbour row length met beyond the capacity
const FLAG_STEPS: u32 = 4u;     // steps advanced on the device
const FLAG_BUILDS: u32 = 5u;    // list builds on the device
const FLAG_ASYM: u32 = 6u;      // pairs listed from one side only (must stay 0)
const FLAG_BASE_STEPS: u32 = 7u; // f32: steps since the host wrote offset_base
const FLAGS: u32 = 8u;

struct Control {
    // 1: the history spring integrates v_t dt; 0: set-up evaluation (law dt = 0).
    history_on: u32,
    // 1: this step's evaluation fills the observation records.
    record: u32,
    pad0: u32, pad1: u32,
}

@group(0) @binding(0) var<storage, read> sys: array<System>;
@group(0) @binding(1) var<storage, read> sysi: array<SystemIndex>;
@group(0) @binding(2) var<storage, read_write> dynr: array<SystemDyn>;
@group(0) @binding(3) var<storage, read_write> flags: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read> psys: array<u32>;
// Particle count: the length of `shape` (one vec4 per particle, never padded; `psys` is
// padded to 16 bytes).
// (h = L/2, radius = D/2, 1/I_par, 1/I_perp)
@group(0) @binding(5) var<storage, read> shape: array<vec4<real>>;
@group(0) @binding(6) var<storage, read_write> pos: array<vec4<real>>;
@group(0) @binding(7) var<storage, read_write> vel: array<vec4<real>>;
@group(0) @binding(8) var<storage, read_write> angm: array<vec4<real>>;
@group(0) @binding(9) var<storage, read_write> angv: array<vec4<real>>;
@group(0) @binding(10) var<storage, read_write> quat: array<vec4<real>>;
@group(0) @binding(11) var<storage, read_write> axis: array<vec4<real>>;
@group(0) @binding(12) var<storage, read_write> force: array<vec4<real>>;
@group(0) @binding(13) var<storage, read_write> torque: array<vec4<real>>;
@group(0) @binding(14) var<storage, read_write> disp: array<vec4<real>>;
@group(0) @binding(15) var<storage, read_write> refax: array<vec4<real>>;
@group(0) @binding(16) var<storage, read_write> image: array<vec4<i32>>;
// Upper rows: partners j > i of particle i, sorted, KU slots per particle.
@group(0) @binding(17) var<storage, read_write> up_j: array<u32>;
// Row lengths and the cell of each particle: (upper, lower, rebuild scratch, cell) per particle.
@group(0) @binding(18) var<storage, read_write> rown: array<u32>;
// Tangential history xi of each upper slot (stride 3).
@group(0) @binding(19) var<storage, read_write> hist: array<real>;
// Output of each upper slot: force on i (3), torque on i (3), torque on j (3), touching (1).
@group(0) @binding(20) var<storage, read_write> pout: array<real>;
// Lower rows: for each partner j < i, sorted, the upper slot of pair (j, i); KL per particle.
@group(0) @binding(21) var<storage, read_write> lo_ref: array<u32>;
// Rebuild scratch: the full sorted row (KMAX) and the carried history of its upper part.
@group(0) @binding(23) var<storage, read_write> new_j: array<u32>;
@group(0) @binding(25) var<storage, read_write> new_hist: array<real>;
// Cell list by counting sort.
@group(0) @binding(27) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(28) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(29) var<storage, read_write> scan_sums: array<u32>;
@group(0) @binding(30) var<storage, read_write> cell_items: array<u32>;
// Observation records: OBS values per particle, reduced to OBS per system.
@group(0) @binding(31) var<storage, read_write> obs_part: array<real>;
@group(0) @binding(32) var<storage, read_write> obs_sys: array<real>;
@group(0) @binding(33) var<storage, read_write> beta: array<atomic<u32>>;
@group(1) @binding(0) var<uniform> ctl: Control;

const PAIR_OUT: u32 = 10u;
const ROW_UP: u32 = 0u;
const ROW_LO: u32 = 1u;
const ROW_NEW: u32 = 2u;
const ROW_CELL: u32 = 3u;

fn real3_of(v: vec4<real>) -> vec3<real> { return v.xyz; }
fn hist_get(k: u32) -> vec3<real> { return vec3<real>(hist[3u * k], hist[3u * k + 1u], hist[3u * k + 2u]); }
fn hist_set(k: u32, v: vec3<real>) { hist[3u * k] = v.x; hist[3u * k + 1u] = v.y; hist[3u * k + 2u] = v.z; }
fn pout_get(k: u32, part: u32) -> vec3<real> {
    let b = PAIR_OUT * k + 3u * part;
    return vec3<real>(pout[b], pout[b + 1u], pout[b + 2u]);
}
fn pout_set(k: u32, part: u32, v: vec3<real>) {
    let b = PAIR_OUT * k + 3u * part;
    pout[b] = v.x; pout[b + 1u] = v.y; pout[b + 2u] = v.z;
}
fn is_finite3(v: vec3<real>) -> bool {
    // NaN fails every comparison; infinities fail the bound.
    return all(abs(v) <= vec3<real>(REAL_MAX));
}
