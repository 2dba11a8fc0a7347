//! The robot field's exact minimum over a cloud: the sequential search with its points
//! pruned by runs ([`Ball`]), and the parallel one over blocks of points. Both name the
//! lowest-indexed point at the exact minimum and leave out points that are not finite.

use nalgebra::{Point3, Vector3};

use super::work::{BALL_FLOPS, BLOCK_BOUND_FLOPS};
use super::*;

impl RobotSdf {
    /// The smallest learned distance from the robot at the configuration of `poses` to any of
    /// `points`, with its query and the index of the point (the lowest at an exact tie).
    /// Points that are not finite are left out; `None` if no point is finite.
    pub fn cloud_query(
        &self,
        panda: &Panda,
        poses: &Poses,
        points: &[Point3<f64>],
    ) -> Option<(usize, RdfQuery)> {
        self.cloud_query_with(panda, poses, points, None, &mut ())
    }

    /// [`RobotSdf::cloud_query`] over a cloud whose runs' balls are made already
    /// ([`CloudRuns`]): the same search and answer, without making each run's ball twice per
    /// query. For the many queries of one cloud (the steps of a control period).
    pub fn cloud_query_runs(
        &self,
        panda: &Panda,
        poses: &Poses,
        runs: &CloudRuns<'_>,
    ) -> Option<(usize, RdfQuery)> {
        self.cloud_query_with(panda, poses, runs.points, Some(&runs.balls), &mut ())
    }

    /// [`RobotSdf::cloud_query`] with the work it did, counted as it ran (for the cost model:
    /// the same search, the same result).
    pub fn cloud_query_counted(
        &self,
        panda: &Panda,
        poses: &Poses,
        points: &[Point3<f64>],
    ) -> Option<(usize, RdfQuery, CloudWork)> {
        let mut work = CloudWork::default();
        let (k, query) = self.cloud_query_with(panda, poses, points, None, &mut work)?;
        work.arithmetic = work.bounds * (TRANSFORM_FLOPS + BOUND_FLOPS)
            + work.spheres * SPHERE_FLOPS
            + work.sphere_centres * TRANSFORM_FLOPS
            + work.blocks * BALL_FLOPS
            + work.block_bounds * BLOCK_BOUND_FLOPS
            + work.joints * JOINT_GRADIENT_FLOPS
            + (0..self.links.len())
                .map(|l| {
                    let field = &self.links[l].field;
                    work.evaluations[l]
                        * (TRANSFORM_FLOPS + ROTATE_FLOPS + field.flops(false).arithmetic)
                        + work.values[l] * (TRANSFORM_FLOPS + field.flops_value().arithmetic)
                })
                .sum::<u64>();
        Some((k, query, work))
    }

    /// The search, with each run's ball from `balls` (one per run, [`CloudRuns`]) or made
    /// where it is needed.
    fn cloud_query_with<T: Tally>(
        &self,
        panda: &Panda,
        poses: &Poses,
        points: &[Point3<f64>],
        balls: Option<&[Option<Ball>]>,
        tally: &mut T,
    ) -> Option<(usize, RdfQuery)> {
        let ball_of = |b: usize, block: &[Point3<f64>]| match balls {
            Some(balls) => balls[b],
            None => Ball::around(block),
        };
        // Runs of `SEARCH_BLOCK` consecutive points are pruned together, by a ball about
        // them. The search takes the run of smallest bound first, whole, to make the best
        // value small early, then visits the other runs in order, skipping those whose bound
        // is above the best, and each point of the rest against the best by the links'
        // rigorous bounds. Ties are kept and go to the lower index, so the answer does not
        // depend on where the search starts.
        let links = self.links.len();
        let spheres = self.spheres(poses);
        tally.sphere_centres(links);
        let mut start: Option<(f64, usize)> = None;
        for (b, block) in points.chunks(SEARCH_BLOCK).enumerate() {
            let Some(ball) = ball_of(b, block) else {
                continue;
            };
            tally.blocks(1);
            tally.block_bounds(links);
            let bound = ball.sphere_bound(&spheres[..links]);
            if start.is_none_or(|(best, _)| bound < best) {
                start = Some((bound, b));
            }
        }
        let (_, first) = start?;
        let mut best: Option<(usize, f64)> = None;
        let visit = |k: usize, best: &mut Option<(usize, f64)>, tally: &mut T| {
            let x = &points[k];
            if !finite(x) {
                return;
            }
            let cutoff = best.map_or(f64::INFINITY, |b| b.1.next_up());
            if let Some(v) = self.closest_value(poses, x, cutoff, &spheres, tally)
                && best.is_none_or(|(bk, bv)| v < bv || k < bk)
            {
                *best = Some((k, v));
            }
        };
        let run = |b: usize| b * SEARCH_BLOCK..((b + 1) * SEARCH_BLOCK).min(points.len());
        for k in run(first) {
            visit(k, &mut best, tally);
        }
        for (b, block) in points.chunks(SEARCH_BLOCK).enumerate() {
            if b == first {
                continue;
            }
            let Some(ball) = ball_of(b, block) else {
                continue;
            };
            // A run whose bound equals the best may hold a tie at a lower index.
            if let Some((_, v)) = best {
                tally.blocks(1);
                if ball.clears(self, poses, &spheres[..links], v, tally) {
                    continue;
                }
            }
            for k in run(b) {
                visit(k, &mut best, tally);
            }
        }
        let (best, _) = best?;
        Some((best, self.query_with(panda, poses, &points[best], tally)))
    }

    /// The value of [`RobotSdf::closest_link`] alone, each piece's field evaluated without
    /// its gradient (the same value to the bit, `BernsteinSdf::distance`): what the cloud
    /// search compares, before it queries the chosen point in full.
    fn closest_value<T: Tally>(
        &self,
        poses: &Poses,
        x: &Point3<f64>,
        cutoff: f64,
        spheres: &[Sphere],
        tally: &mut T,
    ) -> Option<f64> {
        let (order, n) = self.links_below(poses, x, cutoff, Some(spheres), tally);
        let mut best = None;
        let mut bound = cutoff;
        for a in &self.attached {
            let frame = poses.get(a.link) * a.link_from_object;
            let v = a.field.distance(&frame.inverse_transform_point(x).coords);
            tally.attached();
            if v < bound {
                (bound, best) = (v, Some(v));
            }
        }
        for &(lb, k) in &order[..n] {
            if lb >= bound {
                break;
            }
            let l = &self.links[k];
            let v = l
                .field
                .distance(&poses.get(l.link).inverse_transform_point(x).coords);
            tally.value(k);
            if v < bound {
                (bound, best) = (v, Some(v));
            }
        }
        best
    }

    /// The cloud search's answer by evaluating every finite point with no bound but each
    /// link's (the tests' reference): the exact minimum at its lowest index.
    #[cfg(test)]
    pub(crate) fn cloud_query_exhaustive(
        &self,
        panda: &Panda,
        poses: &Poses,
        points: &[Point3<f64>],
    ) -> Option<(usize, RdfQuery)> {
        let mut best: Option<(usize, f64)> = None;
        for (k, x) in points.iter().enumerate().filter(|(_, x)| finite(x)) {
            let (v, ..) = self.closest_link(poses, x, f64::INFINITY, None, &mut ())?;
            if best.is_none_or(|(_, b)| v < b) {
                best = Some((k, v));
            }
        }
        let (k, _) = best?;
        Some((k, self.query(panda, poses, &points[k])))
    }

    /// [`RobotSdf::cloud_query`] for large clouds, over blocks of [`CLOUD_BLOCK`] points in
    /// parallel (`rayon`): the same exact minimum. Each block starts at its point of smallest
    /// bound and prunes against the best distance found by any block so far (shared, read
    /// before each point); a block still reports points that tie the shared best, and the
    /// blocks' results are merged by distance, then index. The chosen point is therefore the
    /// lowest-indexed one at the exact minimum, as the sequential search names it, whatever
    /// the number of threads and their timing.
    pub fn cloud_query_par(
        &self,
        panda: &Panda,
        poses: &Poses,
        points: &[Point3<f64>],
    ) -> Option<(usize, RdfQuery)> {
        use rayon::prelude::*;
        use std::sync::atomic::{AtomicU64, Ordering};
        // f64 → u64 preserving the total order, so the shared best can be an atomic minimum.
        let key = |v: f64| {
            let b = v.to_bits();
            if b >> 63 == 1 { !b } else { b | (1 << 63) }
        };
        let value = |k: u64| f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k });
        let shared = AtomicU64::new(key(f64::INFINITY));
        let spheres = self.spheres(poses);
        let lower = |x: &Point3<f64>| self.lower_bound(&spheres, x);
        let best = points
            .par_chunks(CLOUD_BLOCK)
            .enumerate()
            .filter_map(|(b, block)| {
                let (start, _) = block
                    .iter()
                    .map(lower)
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?;
                let mut local: Option<(usize, f64)> = None;
                for i in std::iter::once(start).chain((0..block.len()).filter(|&i| i != start)) {
                    let known = local.map_or(f64::INFINITY, |l| l.1);
                    let cutoff = known.min(value(shared.load(Ordering::Relaxed)));
                    // Strictly below the next float up: a tie with the shared best is kept.
                    let Some(v) =
                        self.closest_value(poses, &block[i], cutoff.next_up(), &spheres, &mut ())
                    else {
                        continue;
                    };
                    let k = b * CLOUD_BLOCK + i;
                    if local.is_none_or(|(lk, lv)| v < lv || (v == lv && k < lk)) {
                        local = Some((k, v));
                        shared.fetch_min(key(v), Ordering::Relaxed);
                    }
                }
                local
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))?;
        Some((best.0, self.query(panda, poses, &points[best.0])))
    }
}

/// A cloud with the balls about its runs of consecutive points, made once: what the
/// sequential search ([`RobotSdf::cloud_query`]) prunes by, for a cloud searched many times
/// at different configurations ([`RobotSdf::cloud_query_runs`], and
/// [`crate::RobotCloudDistance::runs`]). It borrows the points, so they cannot change under
/// it.
#[derive(Debug, Clone)]
pub struct CloudRuns<'a> {
    points: &'a [Point3<f64>],
    balls: Vec<Option<Ball>>,
}

impl<'a> CloudRuns<'a> {
    /// The runs of `points` (a run without a finite point has no ball and is skipped).
    pub fn new(points: &'a [Point3<f64>]) -> Self {
        Self {
            points,
            balls: points.chunks(SEARCH_BLOCK).map(Ball::around).collect(),
        }
    }

    /// The points.
    pub fn points(&self) -> &'a [Point3<f64>] {
        self.points
    }
}

/// Points per block of [`RobotSdf::cloud_query_par`]: large enough that a block's work (its
/// points' bounds, about 0.1 ms, and the few link fields they leave) outweighs the scheduling.
pub const CLOUD_BLOCK: usize = 2048;

/// Consecutive points the sequential cloud search prunes together ([`Ball`]): small enough
/// that a run of a voxel map's points (sorted by voxel) stays a few cells wide, large enough
/// that a block's ball costs little beside its points' bounds.
const SEARCH_BLOCK: usize = 16;

/// Whether every coordinate of `x` is finite (the cloud searches leave out the others).
fn finite(x: &Point3<f64>) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// A ball about a run of points: their box's centre and half its diagonal.
#[derive(Debug, Clone, Copy)]
struct Ball {
    centre: Point3<f64>,
    radius: f64,
}

impl Ball {
    /// The ball about the finite points of `points`; `None` if there are none.
    fn around(points: &[Point3<f64>]) -> Option<Self> {
        let mut lower = Vector3::repeat(f64::INFINITY);
        let mut upper = Vector3::repeat(f64::NEG_INFINITY);
        for p in points.iter().filter(|p| finite(p)) {
            lower = lower.inf(&p.coords);
            upper = upper.sup(&p.coords);
        }
        (lower.x <= upper.x).then(|| Self {
            centre: Point3::from((lower + upper) / 2.0),
            radius: (upper - lower).norm() / 2.0,
        })
    }

    /// The smallest of the links' sphere bounds (`max(‖x − c‖ − r, 0) + floor`, [`Sphere`])
    /// over the ball, less a rounding allowance: where the search starts.
    fn sphere_bound(&self, spheres: &[Sphere]) -> f64 {
        spheres
            .iter()
            .map(|s| self.over_sphere(s))
            .fold(f64::INFINITY, f64::min)
    }

    /// Link sphere `s`'s bound over the ball.
    fn over_sphere(&self, s: &Sphere) -> f64 {
        let d = (self.centre - s.centre).norm();
        let gap = d - self.radius - s.radius - 1e-12 * (d + self.radius + s.radius + 1.0);
        gap.max(0.0) + s.floor - 1e-12 * (s.floor.abs() + 1.0)
    }

    /// Whether every piece of the robot field is above `threshold` at every point of the
    /// ball, by a lower bound per piece, less a rounding allowance:
    /// - a link's sphere bound ([`Ball::over_sphere`]), and where that is not enough, for a
    ///   ball clear of the link's box, its distance from the box (in the link's frame) less
    ///   its radius plus the smallest face-cell minimum (outside the box the field is the
    ///   nearest box point's value plus the distance to it, [`Bound`]), else the field's
    ///   floor over the box;
    /// - an attached object's field at the ball's centre less the ball's radius (the field
    ///   is 1-Lipschitz, [`Attached::field`]).
    fn clears<T: Tally>(
        &self,
        rdf: &RobotSdf,
        poses: &Poses,
        spheres: &[Sphere],
        threshold: f64,
        tally: &mut T,
    ) -> bool {
        for ((l, b), s) in rdf.links.iter().zip(&rdf.bounds).zip(spheres) {
            tally.block_bounds(1);
            if self.over_sphere(s) > threshold {
                continue;
            }
            tally.block_bounds(1);
            let y = poses
                .get(l.link)
                .inverse_transform_point(&self.centre)
                .coords;
            let outside = y.zip_zip_map(&b.lower, &b.upper, |v, lo, hi| {
                (lo - v).max(v - hi).max(0.0)
            });
            let d = outside.norm();
            let gap = d - self.radius - 1e-12 * (d + y.norm() + self.radius + 1.0);
            let bound = if gap > 0.0 {
                gap + b.face_floor - 1e-12 * (b.face_floor.abs() + 1.0)
            } else {
                b.floor
            };
            if bound <= threshold {
                return false;
            }
        }
        rdf.attached.iter().all(|a| {
            tally.block_bounds(1);
            let frame = poses.get(a.link) * a.link_from_object;
            let y = frame.inverse_transform_point(&self.centre).coords;
            let v = a.field.distance(&y);
            v - self.radius - 1e-12 * (v.abs() + y.norm() + self.radius + 1.0) > threshold
        })
    }
}
