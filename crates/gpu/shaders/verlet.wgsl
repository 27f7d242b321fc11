// Mirrors NeighborList::build of crates/core/src/neighbor/verlet.rs: pairs whose spines are
// closer than (D_i + D_j)/2 + skin, each row sorted by partner, with the history of every pair
// still listed carried over. A pair is always tested with its lower index first, as the core
// does, so that both rows agree.

// Whether pair (a, b), a < b, of system s is listed.
fn near_pair(bs: u32, a: u32, b: u32) -> bool {
    let mi = minimum_image(bs, pos[a].xyz - pos[b].xyz);
    let d = mi.d;
    let sa = shape[a];
    let sb = shape[b];
    let cut = sa.y + sb.y + sys[bs].skin;
    if (sysi[bs].spheres != 0u) { return dot(d, d) < cut * cut; }
    let reach = cut + sa.x + sb.x;
    return dot(d, d) < reach * reach && segment_distance(d, axis[a].xyz, sa.x, axis[b].xyz, sb.x) < cut;
}

// The sorted candidate row of particle i (ascending partner, no duplicate) into new_j; the
// history of its upper part from the current upper row.
@compute @workgroup_size(WG)
fn build_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&shape)) { return; }
    let b = psys[i];
    if (!rebuilding(b)) { return; }
    let s = sys[b];
    let si = sysi[b];
    let r = pos[i].xyz;
    let base = KMAX * i;
    var n = 0u;
    var needed = 0u;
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
                    var listed: bool;
                    if (i < j) { listed = near_pair(b, i, j); } else { listed = near_pair(b, j, i); }
                    if (!listed) { continue; }
                    // Sorted insertion, skipping a partner already met (fewer than three
                    // cells along an axis visit a cell twice).
                    var k = n;
                    while (k > 0u && new_j[base + k - 1u] > j) { k -= 1u; }
                    if (k > 0u && new_j[base + k - 1u] == j) { continue; }
                    needed += 1u;
                    if (n == KMAX) { continue; }
                    for (var m = n; m > k; m -= 1u) { new_j[base + m] = new_j[base + m - 1u]; }
                    new_j[base + k] = j;
                    n += 1u;
                }
            }
        }
    }
    // Split: partners below i (lower row), above i (upper row).
    var lo = 0u;
    while (lo < n && new_j[base + lo] < i) { lo += 1u; }
    let up = n - lo;
    if (needed > n || up > KU || lo > KL) {
        atomicMax(&flags[FLAGS * b + FLAG_OVERFLOW], max(needed, max(up, lo)));
    }
    rown[ROW_SLOTS * i + ROW_NEW] = n;
    // Carry the history over: the old and new upper rows are both sorted.
    let old_n = rown[ROW_SLOTS * i + ROW_UP];
    var o = 0u;
    for (var k = 0u; k < min(up, KU); k++) {
        let j = new_j[base + lo + k];
        while (o < old_n && up_j[KU * i + o] < j) { o += 1u; }
        var xi = vec3<real>(0.0);
        if (o < old_n && up_j[KU * i + o] == j) { xi = hist_get(KU * i + o); }
        let q = KU * i + k;
        new_hist[3u * q] = xi.x; new_hist[3u * q + 1u] = xi.y; new_hist[3u * q + 2u] = xi.z;
    }
}

// Replaces the upper rows by the new ones; resets the displacements and reference axes.
@compute @workgroup_size(WG)
fn commit_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&shape)) { return; }
    if (!rebuilding(psys[i])) { return; }
    let n = rown[ROW_SLOTS * i + ROW_NEW];
    let base = KMAX * i;
    var lo = 0u;
    while (lo < n && new_j[base + lo] < i) { lo += 1u; }
    let up = min(n - lo, KU);
    for (var k = 0u; k < up; k++) {
        let q = KU * i + k;
        up_j[q] = new_j[base + lo + k];
        hist_set(q, vec3<real>(new_hist[3u * q], new_hist[3u * q + 1u], new_hist[3u * q + 2u]));
    }
    rown[ROW_SLOTS * i + ROW_UP] = up;
    rown[ROW_SLOTS * i + ROW_LO] = min(lo, KL);
    disp[i] = vec4<real>(0.0);
    refax[i] = axis[i];
}

// Lower rows: for each partner j < i, the slot of pair (j, i) in j's upper row.
@compute @workgroup_size(WG)
fn lower_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&shape)) { return; }
    let b = psys[i];
    if (!rebuilding(b)) { return; }
    let lo = rown[ROW_SLOTS * i + ROW_LO];
    for (var k = 0u; k < lo; k++) {
        let j = new_j[KMAX * i + k];
        // Binary search of i in j's sorted upper row.
        var a = 0u;
        var e = rown[ROW_SLOTS * j + ROW_UP];
        while (a < e) {
            let m = (a + e) / 2u;
            if (up_j[KU * j + m] < i) { a = m + 1u; } else { e = m; }
        }
        if (a < rown[ROW_SLOTS * j + ROW_UP] && up_j[KU * j + a] == i) {
            lo_ref[KL * i + k] = KU * j + a;
        } else {
            lo_ref[KL * i + k] = NO_SLOT;
            atomicAdd(&flags[FLAGS * b + FLAG_ASYM], 1u);
        }
    }
}
