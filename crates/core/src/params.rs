//! Parameters of a simulation: the contact law, the integrator and the drive.
//!
//! Plain public fields with the paper's values as defaults; [`SimParams::validate`] is the one
//! place where they are checked, so the hot loop never re-checks them.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Everything [`crate::Simulation`] needs besides the particles and the box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Time step, in `sqrt(m/k_n)`. Default 0.01.
    pub dt: f64,
    /// Normal spring constant `k_n`. Default 1 (the unit of force per length).
    pub k_n: f64,
    /// Ratio `k_t / k_n` of the tangential to the normal spring. Default 2/7.
    pub kt_over_kn: f64,
    /// Normal coefficient of restitution `e` of a head-on collision, in (0, 1]; sets the normal
    /// damping `c_n`. Default 0.7; `e = 1` gives `c_n = 0`.
    pub restitution: f64,
    /// Tangential damping `c_t`, in mass per time. Default 0.
    pub c_t: f64,
    /// Coulomb friction coefficient `mu >= 0`. Default 1; 0 is frictionless.
    pub mu: f64,
    /// Mass of every particle. Default 1 (the mass unit).
    pub mass: f64,
    /// Shear rate `gd` of the Lees-Edwards drive, in `1/t`. Default 1e-3; 0 is an unsheared
    /// periodic box.
    pub shear_rate: f64,
    /// Verlet-list skin, in `D_s`. Default 0.1 (the fastest at shear rates of 1e-3 and below for
    /// N = 1000 at phi = 0.58; results do not depend on it).
    pub skin: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            dt: 0.01,
            k_n: 1.0,
            kt_over_kn: 2.0 / 7.0,
            restitution: 0.7,
            c_t: 0.0,
            mu: 1.0,
            mass: 1.0,
            shear_rate: 1e-3,
            skin: 0.1,
        }
    }
}

impl SimParams {
    /// Damping ratio `zeta = -ln e / sqrt(pi^2 + ln^2 e)` of the normal dashpot.
    pub fn damping_ratio(&self) -> f64 {
        let l = self.restitution.ln();
        -l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
    }

    /// Reduced mass `m_eff = m_i m_j / (m_i + m_j)` of a pair (all masses are equal).
    pub fn reduced_mass(&self) -> f64 {
        0.5 * self.mass
    }

    /// Normal damping `c_n = 2 zeta sqrt(m_eff k_n)`; 0.159535... for the defaults.
    pub fn c_n(&self) -> f64 {
        2.0 * self.damping_ratio() * (self.reduced_mass() * self.k_n).sqrt()
    }

    /// Tangential spring `k_t = (k_t/k_n) k_n`.
    pub fn k_t(&self) -> f64 {
        self.kt_over_kn * self.k_n
    }

    /// Duration of a head-on binary collision, `pi / sqrt(k_n/m_eff (1 - zeta^2))`.
    pub fn contact_time(&self) -> f64 {
        let z = self.damping_ratio();
        std::f64::consts::PI / (self.k_n / self.reduced_mass() * (1.0 - z * z)).sqrt()
    }

    /// Checks every field and returns the first one out of range.
    pub fn validate(&self) -> Result<()> {
        fn finite_pos(field: &'static str, v: f64) -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(field, v, "a finite number > 0"))
            }
        }
        fn finite_nonneg(field: &'static str, v: f64) -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(field, v, "a finite number >= 0"))
            }
        }
        finite_pos("k_n", self.k_n)?;
        finite_pos("kt_over_kn", self.kt_over_kn)?;
        finite_pos("mass", self.mass)?;
        finite_nonneg("c_t", self.c_t)?;
        finite_nonneg("mu", self.mu)?;
        finite_nonneg("skin", self.skin)?;
        if !(self.restitution > 0.0 && self.restitution <= 1.0) {
            return Err(Error::invalid(
                "restitution",
                self.restitution,
                "0 < e <= 1",
            ));
        }
        if !self.shear_rate.is_finite() {
            return Err(Error::invalid(
                "shear_rate",
                self.shear_rate,
                "a finite number",
            ));
        }
        finite_pos("dt", self.dt)?;
        // At least 20 steps per collision for the symplectic integrator to resolve it.
        let dt_max = self.contact_time() / 20.0;
        if self.dt > dt_max {
            return Err(Error::invalid(
                "dt",
                self.dt,
                format!(
                    "0 < dt <= {} (a twentieth of the contact time for these `k_n`, `mass` and `restitution`)",
                    crate::error::compact(dt_max)
                ),
            ));
        }
        if self.skin == 0.0 {
            return Err(Error::invalid("skin", self.skin, "a finite number > 0"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_damping() {
        let p = SimParams::default();
        assert!((p.c_n() - 0.159535).abs() < 1e-6, "{}", p.c_n());
        // About 224 steps of dt = 0.01.
        assert!((p.contact_time() / p.dt - 224.0).abs() < 1.0);
        assert_eq!(
            SimParams {
                restitution: 1.0,
                ..p
            }
            .c_n(),
            0.0
        );
    }

    #[test]
    fn out_of_range_is_named() {
        let p = SimParams {
            mu: -1.0,
            ..Default::default()
        };
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("`mu`"), "{e}");
        let p = SimParams {
            dt: 0.5,
            ..Default::default()
        };
        assert!(p.validate().unwrap_err().to_string().contains("`dt`"));
        let p = SimParams {
            restitution: 0.0,
            ..Default::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("restitution")
        );
    }
}
