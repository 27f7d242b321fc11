//! Contact statistics: coordination, side and end contacts, sliding fraction.

use serde::{Deserialize, Serialize};

use crate::contact::Contact;

/// Counts over the contacts of one state. Each contact counts once for each of its particles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    /// Number of touching pairs.
    pub contacts: usize,
    /// Mean coordination number `2 contacts / N`.
    pub coordination: f64,
    /// Side contacts per particle.
    pub side_per_particle: f64,
    /// End (cap) contacts per particle.
    pub end_per_particle: f64,
    /// `R_con = side / end` (infinite when there are side contacts and no end contact, NaN-free:
    /// 0 when there is no contact at all).
    pub side_end_ratio: f64,
    /// Fraction of contacts at the Coulomb limit (0 when `mu = 0`: frictionless contacts carry
    /// no tangential force and are not counted as sliding).
    pub sliding_fraction: f64,
    /// Particles with fewer than 2 contacts (rattlers in the jamming sense use a stricter
    /// count; this is the raw number of particles with 0 or 1 contact).
    pub underconnected: usize,
}

/// `R_con = side / end` of two contact counts (totals or means): infinite when there are side
/// contacts and no end contact, 0 when there is no contact at all (never NaN).
pub fn side_end_ratio(side: f64, end: f64) -> f64 {
    if end > 0.0 {
        side / end
    } else if side > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

/// Side and end contacts of each of `n` particles (each contact counts once for each of its two
/// particles, on the side or the end of that particle).
pub fn side_end_counts(contacts: &[Contact], n: usize) -> (Vec<u32>, Vec<u32>) {
    let (mut side, mut end) = (vec![0u32; n], vec![0u32; n]);
    for c in contacts {
        for (p, s) in [(c.i, c.side_i), (c.j, c.side_j)] {
            if s {
                side[p as usize] += 1
            } else {
                end[p as usize] += 1
            }
        }
    }
    (side, end)
}

/// Contact statistics of `contacts` among `n` particles.
pub fn contact_stats(contacts: &[Contact], n: usize) -> ContactStats {
    let (mut side, mut end, mut sliding) = (0usize, 0usize, 0usize);
    let mut z = vec![0u32; n];
    for c in contacts {
        for s in [c.side_i, c.side_j] {
            if s { side += 1 } else { end += 1 }
        }
        sliding += c.sliding as usize;
        z[c.i as usize] += 1;
        z[c.j as usize] += 1;
    }
    ContactStats::from_counts(
        contacts.len(),
        side,
        end,
        sliding,
        z.iter().filter(|&&k| k < 2).count(),
        n,
    )
}

impl ContactStats {
    /// The statistics from counts over the contacts of `n` particles: touching pairs, side and
    /// end contacts (each contact counting once for each of its particles), sliding contacts
    /// and particles with fewer than 2 contacts (the CPU's counts or a device's sums).
    pub fn from_counts(
        contacts: usize,
        side: usize,
        end: usize,
        sliding: usize,
        underconnected: usize,
        n: usize,
    ) -> ContactStats {
        let nf = n.max(1) as f64;
        ContactStats {
            contacts,
            coordination: 2.0 * contacts as f64 / nf,
            side_per_particle: side as f64 / nf,
            end_per_particle: end as f64 / nf,
            side_end_ratio: side_end_ratio(side as f64, end as f64),
            sliding_fraction: if contacts == 0 {
                0.0
            } else {
                sliding as f64 / contacts as f64
            },
            underconnected,
        }
    }
}

/// Mean coordination number of the non-rattler particles, and the number of rattlers.
///
/// Rattlers are removed iteratively: a particle with fewer than `min_contacts` contacts among
/// the remaining particles is a rattler, and its contacts no longer count for its partners.
/// `min_contacts = d + 1 = 4` is the usual choice for frictionless jamming. Returns
/// `(Z, rattlers)`; `Z = 0` when every particle is a rattler.
pub fn coordination_without_rattlers(
    contacts: &[Contact],
    n: usize,
    min_contacts: u32,
) -> (f64, usize) {
    let mut z = vec![0u32; n];
    for c in contacts {
        z[c.i as usize] += 1;
        z[c.j as usize] += 1;
    }
    let mut rattler = vec![false; n];
    loop {
        let mut changed = false;
        for i in 0..n {
            if !rattler[i] && z[i] < min_contacts {
                rattler[i] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        z.iter_mut().for_each(|k| *k = 0);
        for c in contacts {
            let (i, j) = (c.i as usize, c.j as usize);
            if !rattler[i] && !rattler[j] {
                z[i] += 1;
                z[j] += 1;
            }
        }
    }
    let rattlers = rattler.iter().filter(|&&r| r).count();
    let kept = n - rattlers;
    let links: u64 = z.iter().map(|&k| k as u64).sum();
    let zbar = if kept == 0 {
        0.0
    } else {
        links as f64 / kept as f64
    };
    (zbar, rattlers)
}
