//! One Euro filter (Casiez, Roussel & Vogel, "1€ Filter", CHI 2012) and a
//! velocity/acceleration rate limiter.

use crate::config::OneEuroConfig;

#[inline]
fn alpha(cutoff_hz: f32, dt: f32) -> f32 {
    // α = r / (r + 1) with r = 2π·fc·dt: the first-order low-pass at cut-off fc.
    let r = 2.0 * std::f32::consts::PI * cutoff_hz * dt;
    r / (r + 1.0)
}

/// An adaptive low-pass: little lag when the signal moves fast, strong smoothing at rest.
#[derive(Clone, Debug)]
pub struct OneEuro {
    cfg: OneEuroConfig,
    x: Option<f32>,
    dx: f32,
}

impl OneEuro {
    /// A filter with this tuning.
    pub fn new(cfg: OneEuroConfig) -> Self {
        Self {
            cfg,
            x: None,
            dx: 0.0,
        }
    }

    /// Forgets the history; the next sample passes through unchanged.
    pub fn reset(&mut self) {
        self.x = None;
        self.dx = 0.0;
    }

    /// Filters one sample taken `dt` seconds after the previous one. Non-finite samples or
    /// non-positive `dt` leave the state unchanged and return the last output.
    pub fn filter(&mut self, x: f32, dt: f32) -> f32 {
        let Some(prev) = self.x else {
            if x.is_finite() {
                self.x = Some(x);
            }
            return x;
        };
        if !self.cfg.enabled {
            self.x = Some(x);
            return x;
        }
        if !(x.is_finite() && dt.is_finite() && dt > 0.0) {
            return prev;
        }
        let dx = (x - prev) / dt;
        self.dx += alpha(self.cfg.d_cutoff_hz, dt) * (dx - self.dx);
        let cutoff = self.cfg.min_cutoff_hz + self.cfg.beta * self.dx.abs();
        let y = prev + alpha(cutoff, dt) * (x - prev);
        self.x = Some(y);
        y
    }
}

/// Limits a target trajectory to a speed and an acceleration, braking so that it stops at
/// the goal instead of overshooting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateLimiter {
    /// Current position.
    pub position: f32,
    /// Current velocity.
    pub velocity: f32,
    /// Speed limit (> 0).
    pub max_velocity: f32,
    /// Acceleration limit (> 0).
    pub max_acceleration: f32,
}

impl RateLimiter {
    /// A limiter at rest at `position`.
    pub fn new(position: f32, max_velocity: f32, max_acceleration: f32) -> Self {
        Self {
            position,
            velocity: 0.0,
            max_velocity,
            max_acceleration,
        }
    }

    /// Moves toward `goal` for `dt` seconds. Per call, |Δposition| ≤ max_velocity·dt and
    /// |Δvelocity| ≤ max_acceleration·dt. A non-finite goal or dt changes nothing.
    pub fn step(&mut self, goal: f32, dt: f32) -> f32 {
        if !(goal.is_finite() && dt.is_finite() && dt > 0.0) {
            return self.position;
        }
        let e = goal - self.position;
        let a = self.max_acceleration;
        // Fastest speed from which the goal can still be reached without overshoot, in
        // discrete time: from v = n·a·dt, braking by a·dt per step covers a·dt²·n(n+1)/2, so
        // n = (√(1 + 8|e|/(a·dt²)) − 1)/2. (The continuous √(2a|e|) overshoots by ~a·dt².)
        let adt2 = a * dt * dt;
        let n = 0.5 * ((1.0 + 8.0 * e.abs() / adt2).sqrt() - 1.0);
        let v_brake = n * a * dt;
        let v_reach = e.abs() / dt;
        let v_des = e.signum() * v_brake.min(v_reach).min(self.max_velocity);
        let dv = (v_des - self.velocity).clamp(-a * dt, a * dt);
        self.velocity = (self.velocity + dv).clamp(-self.max_velocity, self.max_velocity);
        self.position += self.velocity * dt;
        self.position
    }

    /// Puts the limiter at rest at `position`.
    pub fn reset(&mut self, position: f32) {
        if position.is_finite() {
            self.position = position;
        }
        self.velocity = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CFG: OneEuroConfig = OneEuroConfig {
        enabled: true,
        min_cutoff_hz: 1.0,
        beta: 0.0,
        d_cutoff_hz: 1.0,
    };

    #[test]
    fn one_euro_with_zero_beta_is_a_first_order_low_pass() {
        // With β = 0 the cut-off is fixed: after one step of a unit step input the output is
        // α = r/(r+1), r = 2π·1 Hz·0.01 s = 0.0628319 → α = 0.0591174.
        let mut f = OneEuro::new(CFG);
        assert_eq!(f.filter(0.0, 0.01), 0.0);
        let y = f.filter(1.0, 0.01);
        assert!((y - 0.059_117_4).abs() < 1e-6, "{y}");
    }

    #[test]
    fn one_euro_lags_less_when_fast() {
        let slow = OneEuroConfig { beta: 0.0, ..CFG };
        let fast = OneEuroConfig { beta: 0.1, ..CFG };
        let (mut a, mut b) = (OneEuro::new(slow), OneEuro::new(fast));
        let (mut ya, mut yb) = (0.0, 0.0);
        for i in 0..30 {
            let x = i as f32 * 3.0; // a 450 °/s ramp at 150 Hz
            ya = a.filter(x, 1.0 / 150.0);
            yb = b.filter(x, 1.0 / 150.0);
        }
        assert!(
            87.0 - yb < 0.5 * (87.0 - ya),
            "beta should cut the lag: {ya} vs {yb}"
        );
    }

    #[test]
    fn one_euro_ignores_nan() {
        let mut f = OneEuro::new(CFG);
        f.filter(5.0, 0.01);
        assert_eq!(f.filter(f32::NAN, 0.01), 5.0);
        assert!(f.filter(5.0, 0.01).is_finite());
    }

    proptest::proptest! {
        #[test]
        fn limiter_respects_both_limits(goals in proptest::collection::vec(-200.0f32..200.0, 1..60),
                                        vmax in 10.0f32..1000.0, amax in 100.0f32..20000.0) {
            let dt = 1.0 / 150.0;
            let mut r = RateLimiter::new(0.0, vmax, amax);
            for g in goals {
                for _ in 0..5 {
                    let (p0, v0) = (r.position, r.velocity);
                    r.step(g, dt);
                    proptest::prop_assert!((r.position - p0).abs() <= vmax * dt * 1.0001);
                    proptest::prop_assert!((r.velocity - v0).abs() <= amax * dt * 1.0001);
                }
            }
        }

        #[test]
        fn limiter_settles_on_the_goal(goal in -90.0f32..90.0) {
            let mut r = RateLimiter::new(0.0, 500.0, 5000.0);
            for _ in 0..300 {
                r.step(goal, 1.0 / 150.0);
            }
            proptest::prop_assert!((r.position - goal).abs() < 1e-3);
        }
    }
}
