//! The Hilbert maps of the four benchmark obstacles: held-out accuracy, and DT on one of them.

use experiments::sdf_fit::fit_hilbert;
use fields::DistanceField;
use nalgebra::Vector2;
use scenario::obstacles::ALL_OBSTACLES;

#[test]
fn every_benchmark_obstacle_is_classified_on_a_held_out_grid() {
    for kind in ALL_OBSTACLES {
        let (map, r) = fit_hilbert(kind).unwrap();
        assert!(r.converged, "{r:?}");
        assert!(r.grid_accuracy >= 0.98, "{r:?}");
        // Near the surface (|Γ| < 0.1 of the size) most points are still right.
        assert!(r.band_accuracy >= 0.95, "{r:?}");
        // Corners are rounded (the triangle's apex most): within 10 % of the size.
        assert!(r.hausdorff < 0.1, "{r:?}");
        // An independent recount on a coarse grid of its own.
        let truth = kind.shape();
        let (mut right, mut total) = (0, 0);
        for i in 0..57 {
            for j in 0..57 {
                let p = Vector2::new(-0.99 + i as f64 * 0.035, -0.99 + j as f64 * 0.035);
                total += 1;
                right += usize::from((map.distance(&p) < 0.0) == (truth.distance(&p) < 0.0));
            }
        }
        assert!(
            right as f64 / total as f64 >= 0.98,
            "{kind:?}: {right}/{total}"
        );
    }
}
