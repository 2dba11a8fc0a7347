//! How a learned skill relates physical states and times to its normalised ones, and the
//! goal and length scale both skill models derive from demonstrations.

use crate::Trajectory;

/// `x_n = (x − goal) / scale`, `s = t / time_scale`: the goal is the origin, the data lie in
/// `[−1, 1]^D`; what one normalised time unit is depends on the model (its docs say).
#[derive(Debug, Clone, PartialEq)]
pub struct Normalisation {
    /// The goal (equilibrium) in physical units.
    pub goal: Vec<f64>,
    /// Length scale (physical units per normalised unit).
    pub scale: f64,
    /// Time scale (seconds per normalised time unit).
    pub time_scale: f64,
}

/// The mean final state of `demos` and the largest coordinate offset of any of their states
/// from it: the goal and length scale of a [`Normalisation`]. `None` without demonstrations,
/// with an empty one, or when nothing moves (the offset is zero or not finite).
pub fn goal_and_scale(demos: &[Trajectory]) -> Option<(Vec<f64>, f64)> {
    let dim = demos.first()?.dim();
    let mut goal = vec![0.0; dim];
    for d in demos {
        if d.is_empty() {
            return None;
        }
        for (g, v) in goal.iter_mut().zip(d.states().get(d.len() - 1)) {
            *g += v / demos.len() as f64;
        }
    }
    let mut scale: f64 = 0.0;
    for d in demos {
        for x in d.states().iter() {
            for (v, g) in x.iter().zip(&goal) {
                scale = scale.max((v - g).abs());
            }
        }
    }
    (scale.is_finite() && scale > 0.0).then_some((goal, scale))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Samples;

    #[test]
    fn goal_is_the_mean_end_and_scale_the_largest_offset() {
        let t = |states: Vec<f64>| {
            Trajectory::new(vec![0.0, 1.0], Samples::from_flat(2, states).unwrap()).unwrap()
        };
        let demos = [t(vec![3.0, 0.0, 1.0, 1.0]), t(vec![-1.0, 2.0, 1.0, 3.0])];
        let (goal, scale) = goal_and_scale(&demos).unwrap();
        assert_eq!(goal, vec![1.0, 2.0]);
        assert_eq!(scale, 2.0);
        assert!(goal_and_scale(&[t(vec![1.0, 1.0, 1.0, 1.0])]).is_none());
        assert!(goal_and_scale(&[]).is_none());
    }
}
