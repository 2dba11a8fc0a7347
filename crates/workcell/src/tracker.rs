//! The joint impedance controller a skill's references go to, simulated. On the robot the
//! skill's integrated output is sent at 5 Hz as the reference of the Panda's joint impedance
//! controller; here each joint follows it as a critically damped second-order system (the
//! stiffness and damping of a tuned impedance controller on a rigid joint), solved in closed
//! form, so the state at any moment of a control period is exact. The ideal tracker (the arm
//! at each reference by the end of its period, at constant speed) is the comparison.

use kinematics_panda::ARM_JOINTS;
use nalgebra::SVector;

use crate::error::WorkcellError;

type Q = SVector<f64, ARM_JOINTS>;

/// The arm's joint positions and velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Positions (rad).
    pub q: Q,
    /// Velocities (rad/s).
    pub qd: Q,
}

impl JointState {
    /// At rest at `q`.
    pub fn at_rest(q: Q) -> Self {
        Self { q, qd: Q::zeros() }
    }
}

/// How the arm follows the references.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tracker {
    /// At the reference by the end of the period, moving at constant speed from where the
    /// period began.
    Ideal,
    /// `q̈ = ω²(r − q) − 2ω q̇` per joint with the reference `r` held over the period:
    /// a critically damped joint impedance of natural frequency `omega` (rad/s).
    Impedance {
        /// Natural frequency (rad/s).
        omega: f64,
    },
}

/// The impedance tracker's default natural frequency (rad/s): 20 rad/s, a 50 ms time constant
/// (a joint stiffness of a few hundred N·m/rad on the Panda's shoulder inertia of about
/// 1 kg·m²). Within one 200 ms period the error to a held reference falls to 9 %.
pub const IMPEDANCE_OMEGA: f64 = 20.0;

impl Default for Tracker {
    /// The impedance tracker at [`IMPEDANCE_OMEGA`].
    fn default() -> Self {
        Tracker::Impedance {
            omega: IMPEDANCE_OMEGA,
        }
    }
}

impl Tracker {
    /// Checks the parameters: a finite, positive natural frequency.
    pub fn validate(&self) -> Result<(), WorkcellError> {
        match *self {
            Tracker::Ideal => Ok(()),
            Tracker::Impedance { omega } if omega.is_finite() && omega > 0.0 => Ok(()),
            Tracker::Impedance { omega } => Err(WorkcellError::Tracker(format!(
                "the natural frequency {omega} rad/s is not finite and positive"
            ))),
        }
    }

    /// The state `t` seconds into a period of length `period` that began at `start` with the
    /// reference `reference` (held over the period). `t` is clamped to `[0, period]`; a
    /// period that is not positive leaves the state at `start`.
    pub fn at(&self, start: &JointState, reference: &Q, period: f64, t: f64) -> JointState {
        if period.is_nan() || period <= 0.0 {
            return *start;
        }
        let t = t.clamp(0.0, period);
        match *self {
            Tracker::Ideal => {
                let qd = (reference - start.q) / period;
                JointState {
                    q: start.q + qd * t,
                    qd,
                }
            }
            Tracker::Impedance { omega } => {
                // e = q − r solves ë + 2ω ė + ω² e = 0: e(t) = (e₀ + (ė₀ + ω e₀) t) e^{−ωt}.
                let decay = (-omega * t).exp();
                let e0 = start.q - reference;
                let c = start.qd + e0 * omega;
                JointState {
                    q: reference + (e0 + c * t) * decay,
                    qd: (start.qd - c * (omega * t)) * decay,
                }
            }
        }
    }

    /// A short name for tables and file names.
    pub fn name(&self) -> &'static str {
        match self {
            Tracker::Ideal => "ideal",
            Tracker::Impedance { .. } => "impedance",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn q_of(v: &[f64]) -> Q {
        Q::from_column_slice(v)
    }

    fn state() -> impl Strategy<Value = (JointState, Q)> {
        (
            proptest::collection::vec(-2.0..2.0f64, 7),
            proptest::collection::vec(-1.0..1.0f64, 7),
            proptest::collection::vec(-2.0..2.0f64, 7),
        )
            .prop_map(|(q, qd, r)| {
                (
                    JointState {
                        q: q_of(&q),
                        qd: q_of(&qd),
                    },
                    q_of(&r),
                )
            })
    }

    proptest! {
        /// The closed form solves the tracker's equation: its second difference against
        /// `ω²(r − q) − 2ω q̇`, and its velocity against the position's central difference.
        #[test]
        fn the_impedance_state_solves_its_equation((start, r) in state(), t in 0.01..0.19f64) {
            let omega = 20.0;
            let tr = Tracker::Impedance { omega };
            let h = 1e-4;
            let (a, b, c) = (
                tr.at(&start, &r, 0.2, t - h),
                tr.at(&start, &r, 0.2, t),
                tr.at(&start, &r, 0.2, t + h),
            );
            let qdd = (c.q - 2.0 * b.q + a.q) / (h * h);
            let wanted = (r - b.q) * (omega * omega) - b.qd * (2.0 * omega);
            prop_assert!((qdd - wanted).amax() < 1e-3 * (1.0 + wanted.amax()));
            let qd = (c.q - a.q) / (2.0 * h);
            prop_assert!((qd - b.qd).amax() < 1e-5 * (1.0 + b.qd.amax()));
        }

        /// Both trackers start where the period began; the ideal one ends at the reference,
        /// the impedance one nearer the reference than it began, for a start at rest.
        #[test]
        fn a_period_starts_at_its_state_and_ends_nearer_the_reference((start, r) in state()) {
            for tr in [Tracker::Ideal, Tracker::default()] {
                let s = tr.at(&start, &r, 0.2, 0.0);
                prop_assert!((s.q - start.q).amax() < 1e-12);
            }
            let end = Tracker::Ideal.at(&start, &r, 0.2, 0.2);
            prop_assert!((end.q - r).amax() < 1e-12);
            let rest = JointState::at_rest(start.q);
            let end = Tracker::default().at(&rest, &r, 0.2, 0.2);
            // e(T) = (1 + ωT) e^{−ωT} e₀ = 5 e^{−4} e₀ at rest.
            let factor = 5.0 * (-4.0f64).exp();
            prop_assert!((end.q - r - (rest.q - r) * factor).amax() < 1e-12);
        }
    }

    #[test]
    fn a_bad_frequency_is_an_error_and_a_bad_period_holds_the_state() {
        assert!(Tracker::Impedance { omega: 0.0 }.validate().is_err());
        assert!(Tracker::Impedance { omega: f64::NAN }.validate().is_err());
        assert!(Tracker::default().validate().is_ok());
        let s = JointState::at_rest(Q::repeat(0.3));
        for period in [0.0, -1.0, f64::NAN] {
            assert_eq!(Tracker::default().at(&s, &Q::zeros(), period, 0.1), s);
        }
    }
}
