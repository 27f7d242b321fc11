//! Periodic replication of a state into a bigger box.

use crate::domain::LeesEdwardsBox;
use crate::error::{Error, Result};
use crate::state::ParticleState;

/// Tiles `state` `copies = [kx, ky, kz]` times along x, y and z.
///
/// Consistent with the Lees-Edwards images: the copy stacked `c` boxes up in y is shifted in x
/// by `c Delta`, and the new box's offset is `ky Delta`. Velocities keep their peculiar part and
/// get the shear profile of the bigger box at the same shear rate. Contact histories are not
/// carried (the result is a fresh state).
pub fn replicate(
    state: &ParticleState,
    bx: &LeesEdwardsBox,
    copies: [usize; 3],
) -> Result<(ParticleState, LeesEdwardsBox)> {
    if copies.iter().any(|&k| k == 0) {
        return Err(Error::invalid(
            "copies",
            format!("{copies:?}"),
            "at least 1 copy in every direction",
        ));
    }
    let [lx, ly, lz] = bx.lengths();
    let [kx, ky, kz] = copies;
    let big = [lx * kx as f64, ly * ky as f64, lz * kz as f64];
    let delta = bx.offset();
    let gd = bx.shear_rate();
    let n = state.len() * kx * ky * kz;
    let (mut pos, mut quat, mut vel, mut omega) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let (mut diam, mut len) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for a in 0..kx {
        for c in 0..ky {
            for b in 0..kz {
                for i in 0..state.len() {
                    let r = state.position[i];
                    let x = (r.x + a as f64 * lx + c as f64 * delta).rem_euclid(big[0]);
                    let y = r.y + c as f64 * ly;
                    let z = r.z + b as f64 * lz;
                    let v = state.velocity[i];
                    let vx = v.x - bx.streaming_velocity(r.y) + gd * (y - 0.5 * big[1]);
                    pos.push([x, y, z]);
                    vel.push([vx, v.y, v.z]);
                    let q = state.orientation[i];
                    quat.push([q.w, q.i, q.j, q.k]);
                    let w = state.angular_velocity[i];
                    omega.push([w.x, w.y, w.z]);
                    diam.push(state.diameter[i]);
                    len.push(state.length[i]);
                }
            }
        }
    }
    let new_state = ParticleState::from_arrays(
        &pos,
        &quat,
        &diam,
        &len,
        Some(&vel),
        Some(&omega),
        state.mass,
    )?;
    let offset = ky as f64 * delta;
    let new_box = LeesEdwardsBox::new(big, gd)?.with_offset(offset);
    Ok((new_state, new_box))
}
