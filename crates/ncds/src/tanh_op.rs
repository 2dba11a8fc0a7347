//! `tanh` as a candle custom operation: candle's own CPU `tanh` calls the scalar library
//! function on one thread (11 ns per element here, a third of an epoch); this one uses the
//! vectorisable [`crate::fast::tanh`] for f32 tensors, splits large tensors over the cores, and
//! computes the backward pass `g·(1 − y²)` in one sweep. f64 tensors use `f64::tanh`, so the
//! f64 reference forward pass is candle's arithmetic exactly.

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

/// Forward `y = tanh(x)`.
pub(crate) struct Tanh;

impl CustomOp1 for Tanh {
    fn name(&self) -> &'static str {
        "sdt-tanh"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let out = match storage {
            CpuStorage::F32(v) => {
                let v = contiguous(v, layout, "tanh")?;
                CpuStorage::F32(par_zip(v, v, |x, _| crate::fast::tanh(f64::from(x)) as f32))
            }
            CpuStorage::F64(v) => {
                let v = contiguous(v, layout, "tanh")?;
                CpuStorage::F64(par_zip(v, v, |x, _| x.tanh()))
            }
            _ => return Err(Error::Msg("tanh: only f32 and f64 are supported".into())),
        };
        Ok((out, layout.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(
            res.contiguous()?
                .apply_op2_no_bwd(&grad_res.contiguous()?, &TanhGrad)?,
        ))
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
    fn forward_and_gradient_match_candle_tanh() {
        let dev = Device::Cpu;
        let data: Vec<f64> = (0..5000).map(|i| (i as f64 - 2500.0) / 500.0).collect();
        let x = Var::from_tensor(&Tensor::from_slice(&data, (50, 100), &dev).unwrap()).unwrap();
        let ours = x.as_tensor().apply_op1(Tanh).unwrap();
        let theirs = x.as_tensor().tanh().unwrap();
        let diff = max_abs_diff(&ours, &theirs);
        assert!(diff < 1e-15);
        let w = Tensor::from_slice(
            &data.iter().map(|v| v.sin()).collect::<Vec<_>>(),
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
        let (a, b) = (
            g1.get(x.as_tensor()).unwrap(),
            g2.get(x.as_tensor()).unwrap(),
        );
        let diff = max_abs_diff(a, b);
        assert!(diff < 1e-14, "{diff}");
        // f32 goes through the fast path: within f32 rounding of the exact value.
        let x32 = x.as_tensor().to_dtype(candle_core::DType::F32).unwrap();
        let y32 = x32
            .apply_op1(Tanh)
            .unwrap()
            .to_dtype(candle_core::DType::F64)
            .unwrap();
        let diff = max_abs_diff(&y32, &theirs);
        assert!(diff < 1e-7, "{diff}");
    }
}
