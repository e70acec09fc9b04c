//! A simulated joint drive: how the simulators (`hikd simulate`, `hikctl sim`, the demo,
//! bench and soak) move the robot from the daemon's velocity commands.
//!
//! A real drive does not jump to the commanded velocity. [`DriveModel::Lag`], the default, is
//! the usual first model of a velocity-controlled joint: the command reaches the drive
//! `delay` periods after the daemon sent it (bus and driver latency), and the joint velocity
//! v follows the delayed command u as a first-order lag of time constant τ, its change per
//! period limited by the joint's acceleration limit a (the drive's current limit):
//!
//! ```text
//! v⁺ = v + clamp((u_{k−delay} − v)(1 − e^{−Δt/τ}), −aΔt, aΔt)
//! q⁺ = q + ½ (v + v⁺) Δt
//! ```
//!
//! (the exact step of `τ v̇ = u − v` over a period with u held, then the saturation; τ = 0 is a
//! drive that reaches each command within one period if its acceleration allows). The
//! defaults, τ = 5 ms and one period of delay, are those of a stiff industrial velocity loop
//! on a 1 kHz bus. [`DriveModel::Ideal`] is the perfect tracking of the first version: q⁺ =
//! q + u Δt. Positions are not clamped: a drive that runs past a limit shows in the results.
//!
//! Allocates only in [`Drive::new`].

use serde::Deserialize;

/// How a simulated joint follows its velocity command (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DriveModel {
    /// The joint moves with the command exactly: q⁺ = q + uΔt.
    Ideal,
    /// Transport delay, first-order velocity lag, acceleration saturation.
    #[serde(rename_all = "kebab-case")]
    Lag {
        /// Velocity-loop time constant τ \[s\] (0: within one period).
        #[serde(default = "default_tau")]
        tau_s: f64,
        /// Transport delay in control periods.
        #[serde(default = "default_delay")]
        delay_periods: u32,
    },
}

fn default_tau() -> f64 {
    DriveModel::DEFAULT_TAU_S
}

fn default_delay() -> u32 {
    DriveModel::DEFAULT_DELAY_PERIODS
}

impl Default for DriveModel {
    /// [`DriveModel::Lag`] with τ = 5 ms and one period of delay.
    fn default() -> Self {
        Self::Lag { tau_s: Self::DEFAULT_TAU_S, delay_periods: Self::DEFAULT_DELAY_PERIODS }
    }
}

impl DriveModel {
    /// The default velocity-loop time constant \[s\].
    pub const DEFAULT_TAU_S: f64 = 0.005;
    /// The default transport delay \[periods\].
    pub const DEFAULT_DELAY_PERIODS: u32 = 1;
    /// The longest delay accepted \[periods\].
    pub const MAX_DELAY_PERIODS: u32 = 1000;

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), DriveError> {
        match *self {
            Self::Ideal => Ok(()),
            Self::Lag { tau_s, delay_periods } => {
                if !(tau_s.is_finite() && (0.0..=10.0).contains(&tau_s)) {
                    return Err(DriveError::Tau(tau_s));
                }
                if delay_periods > Self::MAX_DELAY_PERIODS {
                    return Err(DriveError::Delay(delay_periods));
                }
                Ok(())
            }
        }
    }

    /// Check the parameters and that joints with acceleration limits `amax` can be driven
    /// (the lag saturates at each limit: positive and finite).
    pub fn validate_for(&self, amax: &[f64]) -> Result<(), DriveError> {
        self.validate()?;
        if let Self::Lag { .. } = self
            && let Some((joint, &value)) =
                amax.iter().enumerate().find(|(_, a)| !(a.is_finite() && **a > 0.0))
        {
            return Err(DriveError::Acceleration { joint, value });
        }
        Ok(())
    }

    /// One line for logs and reports, e.g. `lag (τ 5.0 ms, delay 1 period)`.
    pub fn describe(&self) -> String {
        match *self {
            Self::Ideal => "ideal (perfect tracking)".into(),
            Self::Lag { tau_s, delay_periods } => format!(
                "lag (τ {:.1} ms, delay {delay_periods} period{}, acceleration-limited)",
                tau_s * 1e3,
                if delay_periods == 1 { "" } else { "s" }
            ),
        }
    }
}

/// Why a drive model was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    /// τ outside \[0, 10\] s or not finite.
    #[error("drive tau-s {0}: a time constant in [0, 10] s")]
    Tau(f64),
    /// Too long a delay.
    #[error("drive delay-periods {0}: at most {max}", max = DriveModel::MAX_DELAY_PERIODS)]
    Delay(u32),
    /// A joint's acceleration limit is not positive and finite.
    #[error("drive: joint {joint}'s acceleration limit {value} is not positive and finite")]
    Acceleration {
        /// Joint index.
        joint: usize,
        /// The value.
        value: f64,
    },
}

/// The simulated drives of all joints (see the module docs), starting at rest.
#[derive(Debug, Clone)]
pub struct Drive {
    model: DriveModel,
    dt: f64,
    /// 1 − e^{−Δt/τ}.
    alpha: f64,
    amax: Vec<f64>,
    v: Vec<f64>,
    /// The last `delay` commands, `delay` rows of n, the oldest at `head`.
    line: Vec<f64>,
    head: usize,
}

impl Drive {
    /// Drives of `amax.len()` joints with acceleration limits `amax` \[rad/s² | m/s²\] at
    /// period `dt` \[s\], at rest.
    pub fn new(model: DriveModel, dt: f64, amax: &[f64]) -> Result<Self, DriveError> {
        model.validate_for(amax)?;
        let (alpha, delay) = match model {
            DriveModel::Ideal => (1.0, 0),
            DriveModel::Lag { tau_s, delay_periods } => {
                (if tau_s > 0.0 { -(-dt / tau_s).exp_m1() } else { 1.0 }, delay_periods as usize)
            }
        };
        let n = amax.len();
        Ok(Self {
            model,
            dt,
            alpha,
            amax: amax.to_vec(),
            v: vec![0.0; n],
            line: vec![0.0; delay * n],
            head: 0,
        })
    }

    /// The model.
    pub fn model(&self) -> DriveModel {
        self.model
    }

    /// The joints' actual velocities \[rad/s | m/s\].
    pub fn velocity(&self) -> &[f64] {
        &self.v
    }

    /// One period: the newest command `u` (non-finite entries count as 0) goes in, the
    /// positions `q` move. Allocates nothing.
    ///
    /// # Panics
    /// If `u` or `q` do not have one entry per joint.
    pub fn step(&mut self, u: &[f64], q: &mut [f64]) {
        let n = self.v.len();
        assert!(u.len() == n && q.len() == n, "drive: {n} joints");
        let clean = |x: f64| if x.is_finite() { x } else { 0.0 };
        if self.model == DriveModel::Ideal {
            for ((q, v), &u) in q.iter_mut().zip(&mut self.v).zip(u) {
                *v = clean(u);
                *q += *v * self.dt;
            }
            return;
        }
        let delayed = !self.line.is_empty();
        for c in 0..n {
            let target = if delayed {
                // The oldest command out, the newest in its place.
                let slot = &mut self.line[self.head * n + c];
                std::mem::replace(slot, clean(u[c]))
            } else {
                clean(u[c])
            };
            let da = self.amax[c] * self.dt;
            let dv = ((target - self.v[c]) * self.alpha).clamp(-da, da);
            let v1 = self.v[c] + dv;
            q[c] += 0.5 * (self.v[c] + v1) * self.dt;
            self.v[c] = v1;
        }
        if delayed {
            self.head = (self.head + 1) % (self.line.len() / n.max(1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_is_perfect_tracking() {
        let mut d = Drive::new(DriveModel::Ideal, 1e-3, &[1.0, 1.0]).unwrap();
        let mut q = [0.1, -0.2];
        d.step(&[2.0, f64::NAN], &mut q);
        assert_eq!(q, [0.1 + 2.0 * 1e-3, -0.2]);
        assert_eq!(d.velocity(), &[2.0, 0.0]);
    }

    /// The lag's response to a step matches 1 − e^{−t/τ} after the delay, and the
    /// acceleration saturates where the lag would ask for more.
    #[test]
    fn lag_follows_a_step_after_the_delay_and_saturates() {
        let (dt, tau) = (1e-3, 5e-3);
        let model = DriveModel::Lag { tau_s: tau, delay_periods: 2 };
        let mut d = Drive::new(model, dt, &[1e6]).unwrap();
        let mut q = [0.0];
        let mut v = Vec::new();
        for _ in 0..40 {
            d.step(&[1.0], &mut q);
            v.push(d.velocity()[0]);
        }
        assert_eq!((v[0], v[1]), (0.0, 0.0), "two periods of delay");
        for (k, &vk) in v.iter().enumerate().skip(2) {
            let want = 1.0 - (-((k - 1) as f64) * dt / tau).exp();
            assert!((vk - want).abs() < 1e-12, "period {k}: {vk} vs {want}");
        }
        // The position is the trapezoid of the velocities.
        let area: f64 =
            (0..v.len()).map(|k| 0.5 * (v[k] + if k > 0 { v[k - 1] } else { 0.0 })).sum();
        assert!((q[0] - area * dt).abs() < 1e-12);
        // 2 rad/s² saturates: 2 mrad/s per period.
        let mut d =
            Drive::new(DriveModel::Lag { tau_s: tau, delay_periods: 0 }, dt, &[2.0]).unwrap();
        let mut q = [0.0];
        let mut prev = 0.0;
        for _ in 0..100 {
            d.step(&[1.0], &mut q);
            let dv = d.velocity()[0] - prev;
            assert!(dv <= 2.0 * dt * (1.0 + 1e-12), "{dv}");
            prev = d.velocity()[0];
        }
        assert!((prev - 0.2).abs() < 1e-9, "{prev}: 100 periods at the limit");
    }

    #[test]
    fn bad_parameters_are_refused() {
        let lag = |tau_s, delay_periods| DriveModel::Lag { tau_s, delay_periods };
        assert_eq!(Drive::new(lag(-1.0, 1), 1e-3, &[1.0]).unwrap_err(), DriveError::Tau(-1.0));
        assert!(Drive::new(lag(f64::NAN, 1), 1e-3, &[1.0]).is_err());
        assert_eq!(Drive::new(lag(0.0, 5000), 1e-3, &[1.0]).unwrap_err(), DriveError::Delay(5000));
        assert!(matches!(
            Drive::new(lag(0.005, 1), 1e-3, &[1.0, 0.0]),
            Err(DriveError::Acceleration { joint: 1, .. })
        ));
        let toml: DriveModel = toml::from_str("model = \"lag\"\ntau-s = 0.01").unwrap();
        assert_eq!(toml, lag(0.01, 1));
        let toml: DriveModel = toml::from_str("model = \"ideal\"").unwrap();
        assert_eq!(toml, DriveModel::Ideal);
        assert!(toml::from_str::<DriveModel>("model = \"lag\"\ntau = 0.01").is_err());
    }
}
