//! Central finite differences: the independent reference every analytic derivative in the
//! workspace is tested against, and the fallback Jacobian of fields without an analytic one.

use crate::Vector;

/// A step suited to central differences at `x`: `cbrt(ε)·max(1, ‖x‖∞)` (about 6e-6 near the
/// origin), which balances truncation and rounding error for first derivatives.
pub fn default_step<const D: usize>(x: &Vector<D>) -> f64 {
    6e-6 * x.amax().max(1.0)
}

/// Central-difference gradient of a scalar function.
pub fn gradient<const D: usize>(f: impl Fn(&Vector<D>) -> f64, x: &Vector<D>, h: f64) -> Vector<D> {
    let mut g = Vector::<D>::zeros();
    for i in 0..D {
        let mut xp = *x;
        let mut xm = *x;
        xp[i] += h;
        xm[i] -= h;
        g[i] = (f(&xp) - f(&xm)) / (2.0 * h);
    }
    g
}

/// Central-difference Jacobian of a vector function: column `j` is `∂f/∂x_j`.
pub fn jacobian<const D: usize, const M: usize>(
    f: impl Fn(&Vector<D>) -> nalgebra::SVector<f64, M>,
    x: &Vector<D>,
    h: f64,
) -> nalgebra::SMatrix<f64, M, D> {
    let mut j = nalgebra::SMatrix::<f64, M, D>::zeros();
    for c in 0..D {
        let mut xp = *x;
        let mut xm = *x;
        xp[c] += h;
        xm[c] -= h;
        j.set_column(c, &((f(&xp) - f(&xm)) / (2.0 * h)));
    }
    j
}

/// Central-difference Jacobian of a function that can fail (a vector field's velocity, say:
/// `jacobian_result(|y| field.velocity(y), x, h)`), propagating its first error.
pub fn jacobian_result<const D: usize, const M: usize, E>(
    f: impl Fn(&Vector<D>) -> Result<nalgebra::SVector<f64, M>, E>,
    x: &Vector<D>,
    h: f64,
) -> Result<nalgebra::SMatrix<f64, M, D>, E> {
    let mut j = nalgebra::SMatrix::<f64, M, D>::zeros();
    for c in 0..D {
        let mut xp = *x;
        let mut xm = *x;
        xp[c] += h;
        xm[c] -= h;
        j.set_column(c, &((f(&xp)? - f(&xm)?) / (2.0 * h)));
    }
    Ok(j)
}
