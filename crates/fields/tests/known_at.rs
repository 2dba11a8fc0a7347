//! `KnownAt`: the remembered velocity is served only at its own point, bit for bit; everything
//! else is the wrapped field.

use std::cell::Cell;

use fields::{FieldError, KnownAt, LinearSystem, Matrix, Vector, VectorField};

/// A field that counts its evaluations.
struct Counting<'a> {
    inner: LinearSystem<2>,
    calls: &'a Cell<usize>,
}

impl VectorField<2> for Counting<'_> {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        self.calls.set(self.calls.get() + 1);
        self.inner.velocity(x)
    }
    fn jacobian(&self, x: &Vector<2>) -> Result<Matrix<2>, FieldError> {
        self.inner.jacobian(x)
    }
}

#[test]
fn the_known_point_is_served_without_evaluating_and_every_other_point_is_the_field() {
    let calls = Cell::new(0);
    let a = Matrix::<2>::new(-1.0, 0.5, -0.5, -2.0);
    let inner = LinearSystem::new(a, Vector::<2>::new(1.0, -1.0)).unwrap();
    let field = Counting {
        inner: inner.clone(),
        calls: &calls,
    };
    let at = Vector::<2>::new(0.3, 0.7);
    let known = KnownAt::new(&field, at).unwrap();
    assert_eq!(calls.get(), 1);
    assert_eq!(known.velocity(&at).unwrap(), inner.velocity(&at).unwrap());
    let (v, j) = known.velocity_and_jacobian(&at).unwrap();
    assert_eq!(calls.get(), 1, "the known point is not evaluated again");
    assert_eq!((v, j), (inner.velocity(&at).unwrap(), a));
    // Elsewhere, even one ulp away or at the other zero: the field.
    let next = Vector::<2>::new(f64::from_bits(0.3f64.to_bits() + 1), 0.7);
    assert_eq!(
        known.velocity(&next).unwrap(),
        inner.velocity(&next).unwrap()
    );
    assert_eq!(calls.get(), 2);
    let zero = KnownAt::new(&field, Vector::<2>::zeros()).unwrap();
    zero.velocity(&Vector::<2>::new(-0.0, 0.0)).unwrap();
    assert_eq!(calls.get(), 4, "−0 is another point, bit for bit");
    // The wrapped field's errors pass through.
    assert_eq!(
        known.velocity(&Vector::<2>::new(f64::NAN, 0.0)),
        Err(FieldError::NonFiniteInput)
    );
}
