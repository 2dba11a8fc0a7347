//! Strategies for property tests of the workspace (feature `proptest`).

use proptest::prelude::*;

/// Any finite `f64` of either sign, from the subnormals to `f64::MAX`, with ordinary values
/// near the origin drawn often: the inputs of the "every finite query has a finite answer"
/// properties.
pub fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -10.0..10.0,
        prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        Just(f64::MAX),
        Just(f64::MIN),
    ]
}
