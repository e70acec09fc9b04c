//! The velocity damper: one inequality row per close pair.
//!
//! For a pair at signed distance D with unit normal n (from body 1 to body 2) and closest
//! points p₁, p₂, the distance changes at `Ḋ = nᵀ(v₂(p₂) − v₁(p₁))`. The row keeps
//!
//! ```text
//! Ḋ ≥ −ξ (D − d_s) / (d_i − d_s)        (ξ in m/s: the approach speed allowed at D = d_i)
//! ```
//!
//! with both bodies' point Jacobians when both are robot links, and an obstacle's velocity at
//! its witness point moved to the bound as feed-forward: `−nᵀJ₁q̇ ≥ −ξ(D − d_s)/(d_i − d_s) −
//! nᵀv_obs`. So a resting arm moves away from an approaching obstacle.
//!
//! # Convergence, and why ξ does not depend on the rate
//! If the row is active, `Ḋ = −ξ (D − d_s)/(d_i − d_s)`: D − d_s decays exponentially at the
//! rate λ = ξ/(d_i − d_s) and never crosses d_s. Sampled with period Δt and held, one step
//! gives `D⁺ − d_s = (1 − λΔt)(D − d_s)`, so D stays above d_s without overshoot as long as
//! `λΔt = ξΔt/(d_i − d_s) < 1` (1 kHz, d_i − d_s = 0.07 m: any ξ < 70 m/s; 100 Hz: ξ < 7 m/s).
//! The 2014 slide form `ε (D − d_s)/Δt` instead allows an approach speed proportional to the
//! rate, so its ε had to be retuned for every rate (ε = 10000 oscillated, ε = 0.01 crept).
//!
//! # Penetration
//! Below d_s the bound turns positive (a separation speed is demanded), capped at
//! `max_separation_speed` so that a deep penetration makes a bounded demand; the normal keeps
//! its side while the bodies overlap (see [`super::capsule_distance`]), so the demand always
//! pushes apart.

/// Damper parameters of a pair (or of every pair with an obstacle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DamperParams {
    /// Safety distance d_s \[m\]: the row holds D at or above it.
    pub safety_distance: f64,
    /// Influence distance d_i \[m\]: rows exist for pairs closer than this.
    pub influence_distance: f64,
    /// ξ \[m/s\]: the approach speed allowed at D = d_i.
    pub approach_speed: f64,
    /// Cap on the separation speed demanded below d_s \[m/s\].
    pub max_separation_speed: f64,
    /// A row switches on at D < d_i and off at D > d_i + hysteresis \[m\].
    pub hysteresis: f64,
}

impl Default for DamperParams {
    /// The configuration's defaults ([`hik_config::collision::DamperValues::default`]: the 2014
    /// distances d_s = 0.03 m, d_i = 0.10 m and ξ = 1 m/s).
    fn default() -> Self {
        hik_config::collision::DamperValues::default().into()
    }
}

impl DamperParams {
    /// Why the parameters cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), &'static str> {
        let all = [
            self.safety_distance,
            self.influence_distance,
            self.approach_speed,
            self.max_separation_speed,
            self.hysteresis,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err("every damper parameter must be finite");
        }
        if self.safety_distance < 0.0 {
            return Err("the safety distance must be ≥ 0 m");
        }
        if self.influence_distance <= self.safety_distance {
            return Err("the influence distance must exceed the safety distance");
        }
        if self.approach_speed <= 0.0 || self.max_separation_speed < 0.0 || self.hysteresis < 0.0 {
            return Err("speeds and hysteresis must be ≥ 0 (the approach speed > 0)");
        }
        Ok(())
    }

    /// Lower bound on Ḋ at distance D \[m/s\] (before any obstacle feed-forward).
    pub fn lower_bound(&self, distance: f64) -> f64 {
        let ratio =
            (distance - self.safety_distance) / (self.influence_distance - self.safety_distance);
        (-self.approach_speed * ratio).min(self.max_separation_speed)
    }

    /// Whether a pair at `distance` has a row, given whether it had one.
    pub fn is_active(&self, distance: f64, was_active: bool) -> bool {
        if was_active {
            distance <= self.influence_distance + self.hysteresis
        } else {
            distance < self.influence_distance
        }
    }
}
