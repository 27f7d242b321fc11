// Mirrors crates/core/src/neighbor/cell_list.rs: particles binned by counting sort into cells
// at least `range` wide (per system), for the systems that rebuild their list this step.

fn rebuilding(b: u32) -> bool { return atomicLoad(&flags[FLAGS * b + FLAG_REBUILD]) != 0u; }

fn cell_coord(x: real, w: real, n: u32) -> u32 {
    return min(u32(max(floor(x / w), 0.0)), n - 1u);
}

fn cell_index(b: u32, cx: u32, cy: u32, cz: u32) -> u32 {
    let si = sysi[b];
    return si.cell_first + (cx * si.ny + cy) * si.nz + cz;
}

@compute @workgroup_size(WG)
fn cell_count_kernel(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&shape)) { return; }
    let b = psys[i];
    if (!rebuilding(b)) { return; }
    let s = sys[b];
    let si = sysi[b];
    let r = pos[i].xyz;
    let c = cell_index(b, cell_coord(r.x, s.cell_wx, si.nx), cell_coord(r.y, s.cell_wy, si.ny),
                       cell_coord(r.z, s.cell_wz, si.nz));
    rown[ROW_SLOTS * i + ROW_CELL] = c;
    atomicAdd(&cell_count[c], 1u);
}

// Exclusive prefix sum of the counts into cell_start, in blocks of SCAN_WG cells.
var<workgroup> scan_tmp: array<u32, SCAN_WG>;

@compute @workgroup_size(SCAN_WG)
fn scan_local(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
              @builtin(workgroup_id) wid: vec3<u32>) {
    let n = arrayLength(&cell_count);
    let g = gid.x;
    var x = 0u;
    if (g < n) { x = atomicLoad(&cell_count[g]); }
    scan_tmp[lid.x] = x;
    workgroupBarrier();
    for (var off = 1u; off < SCAN_WG; off = off * 2u) {
        var y = 0u;
        if (lid.x >= off) { y = scan_tmp[lid.x - off]; }
        workgroupBarrier();
        scan_tmp[lid.x] += y;
        workgroupBarrier();
    }
    // Inclusive sum within the block, shifted by one: cell_start[g + 1].
    if (g < n) { cell_start[g + 1u] = scan_tmp[lid.x]; }
    if (g == 0u) { cell_start[0] = 0u; }
    if (lid.x == SCAN_WG - 1u) { scan_sums[wid.x] = scan_tmp[lid.x]; }
}

@compute @workgroup_size(1)
fn scan_blocks() {
    let nb = (arrayLength(&cell_count) + SCAN_WG - 1u) / SCAN_WG;
    var acc = 0u;
    for (var k = 0u; k < nb; k++) {
        let x = scan_sums[k];
        scan_sums[k] = acc;
        acc += x;
    }
}

@compute @workgroup_size(SCAN_WG)
fn scan_add(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    let g = gid.x;
    if (g < arrayLength(&cell_count)) { cell_start[g + 1u] += scan_sums[wid.x]; }
}

// Places each particle in its cell; leaves every count at zero for the next build.
@compute @workgroup_size(WG)
fn cell_scatter(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&shape)) { return; }
    if (!rebuilding(psys[i])) { return; }
    let c = rown[ROW_SLOTS * i + ROW_CELL];
    let slot = atomicSub(&cell_count[c], 1u) - 1u;
    cell_items[cell_start[c] + slot] = i;
}
