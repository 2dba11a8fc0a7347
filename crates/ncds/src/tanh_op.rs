//! A hidden layer's bias and `tanh` as one candle custom operation: candle's own CPU `tanh` calls
//! the scalar library function on one thread (11 ns per element here, a third of an epoch), and
//! every separate element-wise operation costs a pass forward and several backward. This one
//! uses the vectorisable [`crate::fast::tanh_f32`] for f32 tensors, splits large tensors over the
//! cores, and computes the backward pass `g·(1 − y²)` in one sweep. f64 tensors use `f64::tanh`,
//! so the f64 reference forward pass is candle's arithmetic exactly.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Error, Layout, Result, Shape, Tensor};

fn contiguous<'a, T>(v: &'a [T], layout: &Layout, op: &str) -> Result<&'a [T]> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| Error::Msg(format!("{op} needs a contiguous input")))?;
    Ok(&v[start..end])
}

/// `out[i] = f(a[i], b[i])`, split over the available cores for long inputs.
fn par_zip<T: Copy + Send + Sync + Default>(
    a: &[T],
    b: &[T],
    f: impl Fn(T, T) -> T + Sync,
) -> Vec<T> {
    let mut out = vec![T::default(); a.len()];
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = a.len().div_ceil(threads).max(1 << 15);
    std::thread::scope(|s| {
        for ((o, x), y) in out
            .chunks_mut(chunk)
            .zip(a.chunks(chunk))
            .zip(b.chunks(chunk))
        {
            let f = &f;
            s.spawn(move || {
                for ((o, &x), &y) in o.iter_mut().zip(x).zip(y) {
                    *o = f(x, y);
                }
            });
        }
    });
    out
}

/// `out[r, c] = f(a[r, c], b[c])` for a row-major `(rows, b.len())` matrix `a`, split over the
/// available cores in blocks of whole rows for large inputs.
fn par_rows<T: Copy + Send + Sync + Default>(
    a: &[T],
    b: &[T],
    f: impl Fn(T, T) -> T + Sync,
) -> Vec<T> {
    let mut out = vec![T::default(); a.len()];
    let cols = b.len().max(1);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rows_per = (a.len() / cols)
        .div_ceil(threads)
        .max((1 << 15) / cols)
        .max(1);
    let chunk = rows_per * cols;
    std::thread::scope(|s| {
        for (o, x) in out.chunks_mut(chunk).zip(a.chunks(chunk)) {
            let f = &f;
            s.spawn(move || {
                for (o, x) in o.chunks_mut(cols).zip(x.chunks(cols)) {
                    for ((o, &x), &y) in o.iter_mut().zip(x).zip(b) {
                        *o = f(x, y);
                    }
                }
            });
        }
    });
    out
}

/// A hidden layer's activation with its bias in one pass: `y = tanh(z + b)` for `z` of shape
/// `(M, N)` and `b` of shape `(N)` (candle would make three tensors of it forward and six
/// passes backward). The backward pass gives `g·(1 − y²)` for `z` and its column sums for `b`.
pub(crate) struct BiasTanh;

impl CustomOp2 for BiasTanh {
    fn name(&self) -> &'static str {
        "sdt-bias-tanh"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (_, n) = l1.shape().dims2()?;
        if l2.shape().dims() != [n] {
            return Err(Error::Msg(format!(
                "bias tanh: bias of shape {:?} for {n} columns",
                l2.shape()
            )));
        }
        let out = match (s1, s2) {
            (CpuStorage::F32(z), CpuStorage::F32(b)) => CpuStorage::F32(par_rows(
                contiguous(z, l1, "bias tanh")?,
                contiguous(b, l2, "bias tanh")?,
                |z, b| crate::fast::tanh_f32(z + b),
            )),
            (CpuStorage::F64(z), CpuStorage::F64(b)) => CpuStorage::F64(par_rows(
                contiguous(z, l1, "bias tanh")?,
                contiguous(b, l2, "bias tanh")?,
                |z, b| (z + b).tanh(),
            )),
            _ => {
                return Err(Error::Msg(
                    "bias tanh: mismatched or unsupported dtypes".into(),
                ));
            }
        };
        Ok((out, l1.shape().clone()))
    }

    fn bwd(
        &self,
        _z: &Tensor,
        _b: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let gz = res
            .contiguous()?
            .apply_op2_no_bwd(&grad_res.contiguous()?, &TanhGrad)?;
        let gb = gz.apply_op1_no_bwd(&ColumnSums)?;
        Ok((Some(gz), Some(gb)))
    }
}

/// The column sums of a contiguous `(M, N)` matrix, row by row (candle's `sum(0)` walks each
/// column with stride `N` on one thread: it was a fifth of an epoch). Accumulates in f64.
struct ColumnSums;

fn column_sums<T: Copy + Into<f64>>(v: &[T], cols: usize, out: impl Fn(f64) -> T) -> Vec<T> {
    let mut acc = vec![0.0f64; cols];
    for row in v.chunks_exact(cols.max(1)) {
        for (a, &x) in acc.iter_mut().zip(row) {
            *a += x.into();
        }
    }
    acc.into_iter().map(out).collect()
}

impl CustomOp1 for ColumnSums {
    fn name(&self) -> &'static str {
        "sdt-column-sums"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let (_, n) = layout.shape().dims2()?;
        let out = match storage {
            CpuStorage::F32(v) => {
                CpuStorage::F32(column_sums(contiguous(v, layout, "column sums")?, n, |x| {
                    x as f32
                }))
            }
            CpuStorage::F64(v) => {
                CpuStorage::F64(column_sums(contiguous(v, layout, "column sums")?, n, |x| x))
            }
            _ => {
                return Err(Error::Msg(
                    "column sums: only f32 and f64 are supported".into(),
                ));
            }
        };
        Ok((out, Shape::from(n)))
    }
}

/// Backward: `(y, g) ↦ g·(1 − y²)`.
struct TanhGrad;

impl CustomOp2 for TanhGrad {
    fn name(&self) -> &'static str {
        "sdt-tanh-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let out = match (s1, s2) {
            (CpuStorage::F32(y), CpuStorage::F32(g)) => CpuStorage::F32(par_zip(
                contiguous(y, l1, "tanh grad")?,
                contiguous(g, l2, "tanh grad")?,
                |y, g| g * (1.0 - y * y),
            )),
            (CpuStorage::F64(y), CpuStorage::F64(g)) => CpuStorage::F64(par_zip(
                contiguous(y, l1, "tanh grad")?,
                contiguous(g, l2, "tanh grad")?,
                |y, g| g * (1.0 - y * y),
            )),
            _ => {
                return Err(Error::Msg(
                    "tanh grad: mismatched or unsupported dtypes".into(),
                ));
            }
        };
        Ok((out, l1.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn max_abs_diff(a: &Tensor, b: &Tensor) -> f64 {
        (a - b)
            .and_then(|d| d.abs())
            .and_then(|d| d.max_all())
            .and_then(|d| d.to_scalar::<f64>())
            .unwrap()
    }

    #[test]
    fn forward_and_gradients_match_candle_add_and_tanh() {
        let dev = Device::Cpu;
        let data: Vec<f64> = (0..5000).map(|i| (i as f64 - 2500.0) / 500.0).collect();
        let bias: Vec<f64> = (0..100).map(|i| (i as f64 - 50.0) / 40.0).collect();
        let z = Var::from_tensor(&Tensor::from_slice(&data, (50, 100), &dev).unwrap()).unwrap();
        let b = Var::from_tensor(&Tensor::from_slice(&bias, 100, &dev).unwrap()).unwrap();
        let ours = z.as_tensor().apply_op2(b.as_tensor(), BiasTanh).unwrap();
        let theirs = z
            .as_tensor()
            .broadcast_add(b.as_tensor())
            .unwrap()
            .tanh()
            .unwrap();
        assert!(max_abs_diff(&ours, &theirs) < 1e-15);
        // A cotangent that differs per element, so a wrong row/column layout shows.
        let w = Tensor::from_slice(
            &data.iter().map(|v| (3.0 * v).sin()).collect::<Vec<_>>(),
            (50, 100),
            &dev,
        )
        .unwrap();
        let g1 = (&ours * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let g2 = (&theirs * &w)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        for v in [&z, &b] {
            let (a, c) = (
                g1.get(v.as_tensor()).unwrap(),
                g2.get(v.as_tensor()).unwrap(),
            );
            assert_eq!(a.dims(), c.dims());
            let diff = max_abs_diff(a, c);
            assert!(diff < 1e-13, "{diff}");
        }
        // f32 goes through the fast path: within f32 rounding of the exact value.
        let (z32, b32) = (
            z.as_tensor().to_dtype(candle_core::DType::F32).unwrap(),
            b.as_tensor().to_dtype(candle_core::DType::F32).unwrap(),
        );
        let y32 = z32
            .apply_op2(&b32, BiasTanh)
            .unwrap()
            .to_dtype(candle_core::DType::F64)
            .unwrap();
        let diff = max_abs_diff(&y32, &theirs);
        assert!(diff < 1e-6, "{diff}");
    }

    #[test]
    fn a_bias_of_the_wrong_length_is_an_error() {
        let dev = Device::Cpu;
        let z = Tensor::zeros((4, 3), candle_core::DType::F64, &dev).unwrap();
        let b = Tensor::zeros(4, candle_core::DType::F64, &dev).unwrap();
        assert!(z.apply_op2(&b, BiasTanh).is_err());
    }
}
