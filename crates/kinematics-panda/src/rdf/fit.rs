//! Fitting one link's field: surface samples with normals, the link's box, the training
//! samples and the Bernstein fit.

use super::*;

/// Area-weighted random points on a mesh's surface (link coordinates) with their outward unit
/// normals.
pub fn surface_samples(
    mesh: &LinkMesh,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<(Point3<f64>, Vector3<f64>)> {
    let tris: Vec<[Point3<f64>; 3]> = mesh.triangles().collect();
    let mut cumulative = Vec::with_capacity(tris.len());
    let mut total = 0.0;
    for [a, b, c] in &tris {
        total += 0.5 * (b - a).cross(&(c - a)).norm();
        cumulative.push(total);
    }
    (0..count)
        .map(|_| {
            let r = rng.random_range(0.0..total);
            let k = cumulative.partition_point(|&c| c < r).min(tris.len() - 1);
            let [a, b, c] = tris[k];
            let (mut u, mut v) = (rng.random::<f64>(), rng.random::<f64>());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let n = (b - a).cross(&(c - a)).normalize();
            (a + u * (b - a) + v * (c - a), n)
        })
        .collect()
}

/// Box–Muller standard normal.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The fitting box of a link mesh: its bounds grown by `margin`.
pub fn link_box(mesh: &LinkMesh, margin: f64) -> (Vector<3>, Vector<3>) {
    let (lo, hi) = mesh.local_bounds();
    let m = Vector3::repeat(margin);
    (lo.coords - m, hi.coords + m)
}

/// Seeded sample points of a link's fitting box, link coordinates: `near_samples` surface
/// points moved along their normal by `N(0, near_sigma)` and `uniform_samples` uniform points,
/// all inside the box. `stream` separates independent sets (0 = the fit's own samples).
pub fn link_samples(mesh: &LinkMesh, config: &RdfConfig, stream: u64) -> Vec<Vector<3>> {
    let (lower, upper) = link_box(mesh, config.margin);
    let seed = config.seed
        ^ (mesh.link.0 as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(config.near_samples + config.uniform_samples);
    for (p, n) in surface_samples(mesh, config.near_samples, &mut rng) {
        let x = p + n * (config.near_sigma * normal(&mut rng));
        points.push(
            x.coords
                .zip_zip_map(&lower, &upper, |v, l, u| v.clamp(l, u)),
        );
    }
    for _ in 0..config.uniform_samples {
        points.push(Vector3::from_fn(|i, _| {
            rng.random_range(lower[i]..upper[i])
        }));
    }
    points
}

/// Fits one link's field to the exact mesh distance at its seeded samples.
pub fn fit_link(mesh: &LinkMesh, config: &RdfConfig) -> Result<(LinkSdf, LinkFit), PandaError> {
    let (lower, upper) = link_box(mesh, config.margin);
    let points = link_samples(mesh, config, 0);
    let distances: Vec<f64> = points
        .iter()
        .map(|x| mesh.signed_distance_local(&Point3::from(*x)))
        .collect();
    let mut fit = FitConfig::new(config.n, lower, upper);
    fit.surface_weight = config.surface_weight;
    fit.surface_band = config.surface_band;
    let (field, stats) = sdf_bp::fit(&fit, &points, &distances, None)
        .map_err(|e| PandaError::Fit(format!("link {}: {e}", mesh.link.0)))?;
    Ok((
        LinkSdf {
            link: mesh.link,
            field,
        },
        LinkFit {
            link: mesh.link,
            stats,
            samples: points.len(),
        },
    ))
}
