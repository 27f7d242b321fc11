// Mirrors crates/core/src/neighbor/cell_list.rs: the particles of each rebuilding system
// binned by counting sort into cells at least `range` wide: counts, a prefix sum by one
// workgroup per system, scatter. These kernels run on the grids `decide` sets: none at all on
// a step where no system rebuilds.

fn cell_coord(x: real, w: real, n: u32) -> u32 {
    return min(u32(max(floor(x / w), 0.0)), n - 1u);
}

fn cell_index(b: u32, cx: u32, cy: u32, cz: u32) -> u32 {
    let si = sysi[b];
    return si.cell_first + (cx * si.ny + cy) * si.nz + cz;
}

@compute @workgroup_size(REBUILD_WG)
fn cell_count_kernel(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = rebuild_list[wid.y];
    let th = thread_of(b, wid.x, lid.x, REBUILD_WG);
    if (!th.ok) { return; }
    let i = th.i;
    let s = sys[b];
    let si = sysi[b];
    let r = pos[i].xyz;
    let c = cell_index(b, cell_coord(r.x, s.cell_wx, si.nx), cell_coord(r.y, s.cell_wy, si.ny),
                       cell_coord(r.z, s.cell_wz, si.nz));
    rown[ROW_SLOTS * i + ROW_CELL] = c;
    atomicAdd(&cell_count[c], 1u);
}

var<workgroup> scan_tmp: array<u32, SCAN_WG>;
var<workgroup> scan_system: u32;

// One workgroup per rebuilding system: the exclusive prefix sum of its cells' counts, from its
// first particle, into cell_start, SCAN_WG cells at a time. The start of its first cell (its
// first particle) and of the cell after its last (the next system's first particle) never
// change; they are written when the ensemble is made.
@compute @workgroup_size(SCAN_WG)
fn scan_cells(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    if (lid.x == 0u) { scan_system = rebuild_list[wid.x]; }
    let b = workgroupUniformLoad(&scan_system);
    let si = sysi[b];
    let cells = si.nx * si.ny * si.nz;
    var carry = si.first;
    for (var base = 0u; base < cells; base += SCAN_WG) {
        let c = base + lid.x;
        var x = 0u;
        if (c < cells) { x = atomicLoad(&cell_count[si.cell_first + c]); }
        scan_tmp[lid.x] = x;
        workgroupBarrier();
        for (var off = 1u; off < SCAN_WG; off = off * 2u) {
            var y = 0u;
            if (lid.x >= off) { y = scan_tmp[lid.x - off]; }
            workgroupBarrier();
            scan_tmp[lid.x] += y;
            workgroupBarrier();
        }
        if (c < cells && c > 0u) { cell_start[si.cell_first + c] = carry + scan_tmp[lid.x] - x; }
        carry += scan_tmp[SCAN_WG - 1u];
        workgroupBarrier();
    }
}

// Places each particle in its cell; leaves every count at zero for the next build.
@compute @workgroup_size(REBUILD_WG)
fn cell_scatter(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let b = rebuild_list[wid.y];
    let th = thread_of(b, wid.x, lid.x, REBUILD_WG);
    if (!th.ok) { return; }
    let i = th.i;
    let c = rown[ROW_SLOTS * i + ROW_CELL];
    let place = atomicSub(&cell_count[c], 1u) - 1u;
    cell_items[cell_start[c] + place] = i;
}
