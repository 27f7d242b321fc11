// Mirrors NeighborList::build of crates/core/src/neighbor/verlet.rs: pairs whose spines are
// closer than (D_i + D_j)/2 + skin, each row sorted by partner, with the history of every pair
// still listed carried over. A pair is always tested with its lower index first, as the core
// does, so that both rows agree.

// Whether pair (a, b), a < b, of system s is listed. Candidates beyond the system's range
// (no pair of it reaches that far) are told from their positions alone.
fn near_pair(bs: u32, a: u32, b: u32) -> bool {
    let mi = minimum_image(bs, pos[a].xyz - pos[b].xyz);
    let d = mi.d;
    let range = sys[bs].range;
    if (dot(d, d) >= range * range) { return false; }
    let sa = shape[a];
    let sb = shape[b];
    let cut = sa.y + sb.y + sys[bs].skin;
    if (sysi[bs].spheres != 0u) { return dot(d, d) < cut * cut; }
    let reach = cut + sa.x + sb.x;
    return dot(d, d) < reach * reach && segment_distance(d, axis[a].xyz, sa.x, axis[b].xyz, sb.x) < cut;
}

// Each thread's new rows, sorted as they are built, in workgroup memory: entry k of the
// thread at lane l is rows[k * REBUILD_WG + l]; upper partners in k < KU, lower ones after.
var<workgroup> rows: array<u32, REBUILD_WG * (KU + KL)>;

fn row_at(k: u32, lane: u32) -> u32 { return k * REBUILD_WG + lane; }

// Inserts j into the sorted row of `cap` entries starting at entry `first` that holds `n`;
// returns whether it was new (a partner met twice is skipped: with fewer than three cells
// along an axis a cell is visited twice). A full row only counts it.
struct Inserted { n: u32, new_partner: bool, }
fn insert_sorted(first: u32, cap: u32, n: u32, lane: u32, j: u32) -> Inserted {
    var k = n;
    while (k > 0u && rows[row_at(first + k - 1u, lane)] > j) { k -= 1u; }
    if (k > 0u && rows[row_at(first + k - 1u, lane)] == j) { return Inserted(n, false); }
    if (n == cap) { return Inserted(n, true); }
    for (var m = n; m > k; m -= 1u) { rows[row_at(first + m, lane)] = rows[row_at(first + m - 1u, lane)]; }
    rows[row_at(first + k, lane)] = j;
    return Inserted(n + 1u, true);
}

// The new rows of particle i of a rebuilding system: candidates from the 27 cells around it,
// sorted into an upper row (partners above i) and a lower row (below). The upper row replaces
// the old one, carrying the history and touching bit of every pair still listed; the lower row
// holds partners until `lower_row` points each at its pair's slot. Resets the displacement and
// reference axis.
@compute @workgroup_size(REBUILD_WG)
fn build_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = rebuild_list[wid.y];
    let th = thread_of(b, wid.x, lid.x, REBUILD_WG);
    if (!th.ok) { return; }
    let i = th.i;
    let lane = lid.x;
    let s = sys[b];
    let si = sysi[b];
    let r = pos[i].xyz;
    var up = 0u;
    var lo = 0u;
    var need_up = 0u;
    var need_lo = 0u;
    let cy0 = i32(cell_coord(r.y, s.cell_wy, si.ny));
    let cz0 = i32(cell_coord(r.z, s.cell_wz, si.nz));
    for (var dy = -1; dy <= 1; dy++) {
        var cy = cy0 + dy;
        var x = r.x;
        if (cy < 0) { x = wrap_x(b, r.x + dynr[b].offset); }
        else if (cy >= i32(si.ny)) { x = wrap_x(b, r.x - dynr[b].offset); }
        cy = (cy + i32(si.ny)) % i32(si.ny);
        let cx0 = i32(cell_coord(x, s.cell_wx, si.nx));
        for (var dx = -1; dx <= 1; dx++) {
            let cx = (cx0 + dx + i32(si.nx)) % i32(si.nx);
            for (var dz = -1; dz <= 1; dz++) {
                let cz = (cz0 + dz + i32(si.nz)) % i32(si.nz);
                let c = cell_index(b, u32(cx), u32(cy), u32(cz));
                for (var e = cell_start[c]; e < cell_start[c + 1u]; e++) {
                    let j = cell_items[e];
                    if (j == i) { continue; }
                    if (i < j) {
                        if (!near_pair(b, i, j)) { continue; }
                        let ins = insert_sorted(0u, KU, up, lane, j);
                        up = ins.n;
                        need_up += select(0u, 1u, ins.new_partner);
                    } else {
                        if (!near_pair(b, j, i)) { continue; }
                        let ins = insert_sorted(KU, KL, lo, lane, j);
                        lo = ins.n;
                        need_lo += select(0u, 1u, ins.new_partner);
                    }
                }
            }
        }
    }
    if (need_up > KU || need_lo > KL) {
        atomicMax(&flags[FLAGS * b + FLAG_OVERFLOW], max(need_up, need_lo));
    }
    // The lower row out first: its workgroup memory then holds, for each new upper slot, the
    // old slot its pair had (NO_SLOT for a new pair; KL == KU). Both rows are sorted.
    for (var k = 0u; k < lo; k++) { lo_ref_st(slot(k, i), rows[row_at(KU + k, lane)]); }
    let old_n = rown[ROW_SLOTS * i + ROW_UP];
    var new_bits: array<u32, TOUCH_WORDS>;
    var o = 0u;
    for (var k = 0u; k < up; k++) {
        let j = rows[row_at(k, lane)];
        while (o < old_n && up_j_ld(slot(o, i)) < j) { o += 1u; }
        var was = NO_SLOT;
        if (o < old_n && up_j_ld(slot(o, i)) == j) {
            was = o;
            if (touching(o, i)) { new_bits[k / 32u] |= 1u << (k % 32u); }
        }
        rows[row_at(KU + k, lane)] = was;
    }
    // Histories carried in place: pairs that move to a lower slot in ascending order, then
    // those that move to a higher one in descending order (the pairing of old and new slots
    // is monotone, so neither overwrites a history the other still needs), new pairs last.
    for (var k = 0u; k < up; k++) {
        let was = rows[row_at(KU + k, lane)];
        if (was != NO_SLOT && was > k) { hist_set(slot(k, i), hist_get(slot(was, i))); }
    }
    for (var k = up; k > 0u; k -= 1u) {
        let was = rows[row_at(KU + k - 1u, lane)];
        if (was != NO_SLOT && was < k - 1u) { hist_set(slot(k - 1u, i), hist_get(slot(was, i))); }
    }
    for (var k = 0u; k < up; k++) {
        if (rows[row_at(KU + k, lane)] == NO_SLOT) { hist_set(slot(k, i), vec3<real>(0.0)); }
        up_j_st(slot(k, i), rows[row_at(k, lane)]);
    }
    for (var w = 0u; w < TOUCH_WORDS; w++) { touch[slot(w, i)] = new_bits[w]; }
    rown[ROW_SLOTS * i + ROW_UP] = up;
    rown[ROW_SLOTS * i + ROW_LO] = lo;
    disp[i] = vec4<real>(0.0);
    refax[i] = axis[i];
}

// Lower rows: for each partner j < i (as `build_rows` left them), the slot of pair (j, i) in
// j's new upper row (run by `pair_forces` on a rebuild, once every upper row is built).
fn lower_row(i: u32, b: u32) {
    let lo = rown[ROW_SLOTS * i + ROW_LO];
    for (var k = 0u; k < lo; k++) {
        let j = lo_ref_ld(slot(k, i));
        // Binary search of i in j's sorted upper row.
        let n = rown[ROW_SLOTS * j + ROW_UP];
        var a = 0u;
        var e = n;
        while (a < e) {
            let m = (a + e) / 2u;
            if (up_j_ld(slot(m, j)) < i) { a = m + 1u; } else { e = m; }
        }
        if (a < n && up_j_ld(slot(a, j)) == i) {
            lo_ref_st(slot(k, i), slot(a, j));
        } else {
            lo_ref_st(slot(k, i), NO_SLOT);
            atomicAdd(&flags[FLAGS * b + FLAG_ASYM], 1u);
        }
    }
}
