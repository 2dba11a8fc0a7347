//! The field: the distance from a configuration's prefix to the stored touching prefixes,
//! turned to the point's angle about joint 1 and blended over the grid, and its minimum over
//! a point cloud as a `fields::ConfigDistanceField<7>`.

use std::f64::consts::TAU;

use fields::{ConfigDistanceField, Matrix, Vector};
use kinematics_panda::{ARM_JOINTS, Panda, RobotHulls};
use nalgebra::Point3;

use crate::data::CdfData;
use crate::error::CdfError;

pub(crate) type Q = Vector<ARM_JOINTS>;
pub(crate) type M = Matrix<ARM_JOINTS>;

/// The distance (rad) given where no touching configuration is known: beyond the grid, or at
/// nodes where no start reached the point (out of the robot's reach).
pub const NO_TOUCH: f64 = TAU;

/// The field at one point: `Γ`, `∇_q Γ` and `∇²_q Γ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CdfJet {
    /// `Γ` (rad).
    pub distance: f64,
    /// `∇_q Γ`.
    pub grad: Q,
    /// `∇²_q Γ`.
    pub hess: M,
}

impl CdfJet {
    /// The same jet with the opposite sign (a point inside the robot).
    pub fn negated(self) -> Self {
        Self {
            distance: -self.distance,
            grad: -self.grad,
            hess: -self.hess,
        }
    }

    /// Nothing known: [`NO_TOUCH`] with zero derivatives.
    pub(crate) fn none() -> Self {
        Self {
            distance: NO_TOUCH,
            grad: Q::zeros(),
            hess: M::zeros(),
        }
    }
}

/// How a node's distance is read off its nearest stored touching prefix `z`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Estimate {
    /// `|q − z|`: exact on the stored set, an overestimate everywhere else.
    #[default]
    Point,
    /// `|ν · (q − z)|`, the distance to the touching set's tangent plane at `z` (`ν` its
    /// stored normal): right to first order near `z`, with gradient `±ν` and no curvature.
    Plane,
    /// The plane's distance `s = ν · (q − z)` while `q`'s offset along the plane,
    /// `t = |q − z − s ν|`, is within `trust` (rad); beyond, `√(s² + (t − trust)²)`, which
    /// grows back towards `|q − z|`: the plane is trusted only near `z`.
    Trusted(f64),
}

/// The configuration-space distance field of [`CdfData`].
#[derive(Debug, Clone, PartialEq)]
pub struct Cdf {
    data: CdfData,
    estimate: Estimate,
    /// Per node, every piece's prefixes in the order of their joint-1 values.
    order: Vec<ByFirstJoint>,
}

/// A node's stored prefixes, every piece's together, sorted by their first joint: the search
/// for the nearest walks outward from the query's joint 1 and stops once that joint's
/// difference alone exceeds the best distance found.
#[derive(Debug, Clone, PartialEq)]
struct ByFirstJoint {
    /// The prefixes' joint-1 values, ascending.
    first: Vec<f64>,
    /// Each one's piece and index in the piece's set.
    at: Vec<(usize, usize)>,
}

impl ByFirstJoint {
    fn new(sets: &[crate::data::ContactSet]) -> Self {
        let mut all: Vec<(f64, usize, usize)> = sets
            .iter()
            .enumerate()
            .flat_map(|(c, set)| (0..set.len()).map(move |s| (set.prefix(s)[0], c, s)))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self {
            first: all.iter().map(|a| a.0).collect(),
            at: all.iter().map(|a| (a.1, a.2)).collect(),
        }
    }
}

impl Cdf {
    /// The field of `data`.
    pub fn new(data: CdfData) -> Result<Self, CdfError> {
        let shaped = data.nodes.len() == data.grid.len()
            && data.nodes.iter().all(|sets| {
                sets.len() == data.contacts.len()
                    && sets.iter().zip(&data.contacts).all(|(s, c)| {
                        s.joints == c.joints
                            && s.prefixes.len() % c.joints == 0
                            && s.normals.len() == s.prefixes.len()
                    })
            });
        if !shaped {
            return Err(CdfError::Mismatch(
                "the node sets do not match the grid and its contacts".into(),
            ));
        }
        if !data.nodes.iter().flatten().all(|set| {
            set.prefixes.iter().all(|v| v.is_finite()) && set.normals.iter().all(|v| v.is_finite())
        }) {
            return Err(CdfError::Mismatch(
                "a stored prefix or normal is not finite".into(),
            ));
        }
        let order = data
            .nodes
            .iter()
            .map(|sets| ByFirstJoint::new(sets))
            .collect();
        Ok(Self {
            data,
            estimate: Estimate::Point,
            order,
        })
    }

    /// The same field read with `estimate`.
    pub fn with_estimate(self, estimate: Estimate) -> Self {
        Self { estimate, ..self }
    }

    /// How it reads a node's distance.
    pub fn estimate(&self) -> Estimate {
        self.estimate
    }

    /// The data.
    pub fn data(&self) -> &CdfData {
        &self.data
    }

    /// The unsigned distance from `q` to the touching set of `p` (see the crate's docs), with
    /// its gradient and Hessian; [`NO_TOUCH`] with zero derivatives where none is known.
    ///
    /// At each of the four nodes around `p` in `(r, z)`, the distance is that from `q`'s
    /// prefix to the nearest stored prefix turned by `p`'s angle `φ` about joint 1 (by `φ` or
    /// `φ ± 2π`, whichever stays within joint 1's limits): `ρ = |q − z|` over the prefix,
    /// gradient `(q − z)/ρ`, Hessian `(P − u uᵀ)/ρ` (`P` the prefix's identity). The nodes
    /// are blended with bilinear weights, those without data left out. At a node,
    /// `q − Γ ∇Γ` is the stored touching configuration itself. With [`Estimate::Plane`] a
    /// node's distance is instead that to the tangent plane of the touching set at the
    /// nearest prefix, `|ν · (q − z)|`, with gradient `±ν` and a zero Hessian; `q − Γ ∇Γ`
    /// then lands on that plane.
    pub fn unsigned(&self, p: &Point3<f64>, q: &Q) -> Result<CdfJet, CdfError> {
        if !p.coords.iter().all(|v| v.is_finite()) {
            return Err(CdfError::NonFinite("point"));
        }
        if !q.iter().all(|v| v.is_finite()) {
            return Err(CdfError::NonFinite("configuration"));
        }
        let g = &self.data.grid;
        let r = p.x.hypot(p.y);
        let phi = if r > 0.0 { p.y.atan2(p.x) } else { 0.0 };
        let u = (r - g.r0) / g.spacing;
        let v = (p.z - g.z0) / g.spacing;
        let inside = |x: f64, n: usize| (0.0..=(n - 1) as f64).contains(&x);
        if !inside(u, g.nr) || !inside(v, g.nz) {
            return Ok(CdfJet::none());
        }
        let (i, j) = ((u as usize).min(g.nr - 2), (v as usize).min(g.nz - 2));
        let (fu, fv) = (u - i as f64, v - j as f64);
        let corners = [
            (i, j, (1.0 - fu) * (1.0 - fv)),
            (i + 1, j, fu * (1.0 - fv)),
            (i, j + 1, (1.0 - fu) * fv),
            (i + 1, j + 1, fu * fv),
        ];
        let mut total = 0.0;
        let mut jet = CdfJet {
            distance: 0.0,
            grad: Q::zeros(),
            hess: M::zeros(),
        };
        for (a, b, w) in corners {
            if w == 0.0 {
                continue;
            }
            let Some((rho, delta, joints, normal)) = self.nearest(b * g.nr + a, q, phi) else {
                continue;
            };
            total += w;
            let trust = match self.estimate {
                Estimate::Point => None,
                Estimate::Plane => Some(f64::INFINITY),
                Estimate::Trusted(t) => Some(t),
            };
            if let Some(trust) = trust {
                let (value, grad, hess) = trusted_plane(&delta, &normal, joints, trust);
                jet.distance += w * value;
                jet.grad += grad * w;
                jet.hess += hess * w;
                continue;
            }
            jet.distance += w * rho;
            if rho > 0.0 {
                let unit = delta / rho;
                jet.grad += unit * w;
                let mut h = -unit * unit.transpose();
                for k in 0..joints {
                    h[(k, k)] += 1.0;
                }
                jet.hess += h * (w / rho);
            }
        }
        if total == 0.0 {
            return Ok(CdfJet::none());
        }
        jet.distance /= total;
        jet.grad /= total;
        jet.hess /= total;
        Ok(jet)
    }

    /// At node `k`, the stored prefix turned by `phi` nearest `q`: its distance, `q` minus it
    /// over the prefix (zero beyond), the prefix's length and its normal (zero beyond).
    ///
    /// Exact (the minimum over every stored prefix and every turn within joint 1's limits):
    /// for each turn, the prefixes whose turned joint 1 is within the limits are a range of
    /// the node's joint-1 order, walked outward from `q₁`; a direction stops once joint 1's
    /// squared difference alone reaches the best found, and a prefix's sum stops as soon as
    /// it does.
    pub(crate) fn nearest(&self, k: usize, q: &Q, phi: f64) -> Option<(f64, Q, usize, Q)> {
        let [lo, hi] = self.data.limits[0];
        let order = &self.order[k];
        let sets = &self.data.nodes[k];
        let mut bound = f64::INFINITY;
        let mut best: Option<(usize, f64)> = None;
        for turn in [phi, phi - TAU, phi + TAU] {
            let first = &order.first;
            let a = first.partition_point(|&z0| z0 + turn < lo);
            let b = first.partition_point(|&z0| z0 + turn <= hi);
            if a >= b {
                continue;
            }
            let m = a + first[a..b].partition_point(|&z0| z0 + turn < q[0]);
            // Whether the walk goes on past prefix `i` (sorted, so the joint-1 term only
            // grows from here in its direction).
            let mut visit = |i: usize| {
                let d0 = q[0] - (first[i] + turn);
                let mut rr = d0 * d0;
                if rr >= bound {
                    return false;
                }
                let (c, s) = order.at[i];
                for (qi, zi) in q.iter().zip(sets[c].prefix(s)).skip(1) {
                    rr += (qi - zi) * (qi - zi);
                    if rr >= bound {
                        return true;
                    }
                }
                bound = rr;
                best = Some((i, turn));
                true
            };
            for i in (a..m).rev() {
                if !visit(i) {
                    break;
                }
            }
            for i in m..b {
                if !visit(i) {
                    break;
                }
            }
        }
        let (i, turn) = best?;
        let (c, s) = order.at[i];
        let set = &sets[c];
        let z = set.prefix(s);
        let (mut delta, mut normal) = (Q::zeros(), Q::zeros());
        for i in 0..set.joints {
            delta[i] = q[i] - z[i] - if i == 0 { turn } else { 0.0 };
            normal[i] = set.normal(s)[i];
        }
        Some((bound.sqrt(), delta, set.joints, normal))
    }
}

/// [`Estimate::Trusted`]'s distance at the offset `delta` from a stored prefix with unit
/// normal `normal` (both zero beyond the prefix's `joints`), with gradient and Hessian.
pub(crate) fn trusted_plane(delta: &Q, normal: &Q, joints: usize, trust: f64) -> (f64, Q, M) {
    let s = normal.dot(delta);
    let along = delta - normal * s;
    let t = along.norm();
    let side = if s < 0.0 { -1.0 } else { 1.0 };
    if t <= trust {
        return (s.abs(), normal * side, M::zeros());
    }
    let u = t - trust;
    let value = (s * s + u * u).sqrt();
    let b = along / t;
    let grad = (normal * s + b * u) / value;
    // ∇²√(s² + u²) = (∇s∇sᵀ + ∇u∇uᵀ + u∇²u)/Γ − ∇Γ∇Γᵀ/Γ, with ∇s = ν, ∇u = b and
    // ∇²u = (P − ννᵀ − bbᵀ)/t on the prefix.
    let mut flat = -normal * normal.transpose() - b * b.transpose();
    for k in 0..joints {
        flat[(k, k)] += 1.0;
    }
    let hess = (normal * normal.transpose() + b * b.transpose() + flat * (u / t)
        - grad * grad.transpose())
        / value;
    (value, grad, hess)
}

/// A configuration-space distance field asked about one point at a time: what
/// [`CdfCloud`] takes the minimum of.
pub trait PointConfigField: Sync {
    /// Whether [`PointConfigField::jet`] is signed (negative where the point is inside the
    /// robot); an unsigned field is signed by the cloud from the exact distance.
    fn is_signed(&self) -> bool;

    /// `Γ(p, q)` with `∇_q Γ` and, if `hessian`, `∇²_q Γ` (zero otherwise); [`NO_TOUCH`] with
    /// zero derivatives where nothing is known.
    fn jet(&self, p: &Point3<f64>, q: &Q, hessian: bool) -> Result<CdfJet, CdfError>;

    /// `Γ(pᵢ, q)` alone for many points (`out` as long as `points`; [`NO_TOUCH`] where a
    /// point is not finite). The default asks [`PointConfigField::jet`] point by point.
    fn values(&self, points: &[Point3<f64>], q: &Q, out: &mut [f64]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        for (p, v) in points.iter().zip(out.iter_mut()) {
            *v = self.jet(p, q, false).map_or(NO_TOUCH, |j| j.distance);
        }
    }
}

impl PointConfigField for Cdf {
    fn is_signed(&self) -> bool {
        false
    }

    fn jet(&self, p: &Point3<f64>, q: &Q, _hessian: bool) -> Result<CdfJet, CdfError> {
        self.unsigned(p, q)
    }
}

/// A field against a fixed point cloud as a `fields::ConfigDistanceField<7>`:
/// `Γ(q) = min_points Γ(p, q)`, with the derivatives of the nearest point. An unsigned field
/// ([`Cdf`]) is signed point by point by whether the point is inside the robot's hulls at `q`
/// (negative inside); a signed one ([`crate::CdfNet`]) is asked for all the values first,
/// in batches, and for its derivatives at the nearest point only.
#[derive(Debug)]
pub struct CdfCloud<'a, F: PointConfigField + ?Sized = Cdf> {
    /// The field.
    pub cdf: &'a F,
    /// The robot, for the signs.
    pub panda: &'a Panda,
    /// Its pieces, for the signs.
    pub hulls: &'a RobotHulls,
    /// The points (base frame, finite).
    pub points: &'a [Point3<f64>],
}

impl<F: PointConfigField + ?Sized> Clone for CdfCloud<'_, F> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<F: PointConfigField + ?Sized> Copy for CdfCloud<'_, F> {}

/// Points whose values a signed cloud asks for at a time.
const CLOUD_BATCH: usize = 64;

impl<F: PointConfigField + ?Sized> CdfCloud<'_, F> {
    fn nearest(&self, q: &Q, hessian: bool) -> CdfJet {
        let mut best = CdfJet {
            distance: f64::INFINITY,
            ..CdfJet::none()
        };
        if self.cdf.is_signed() {
            let mut values = [0.0; CLOUD_BATCH];
            let mut at = None;
            for (c, chunk) in self.points.chunks(CLOUD_BATCH).enumerate() {
                let out = &mut values[..chunk.len()];
                self.cdf.values(chunk, q, out);
                for (k, v) in out.iter().enumerate() {
                    if *v < best.distance {
                        best.distance = *v;
                        at = Some(c * CLOUD_BATCH + k);
                    }
                }
            }
            return at
                .and_then(|k| self.cdf.jet(&self.points[k], q, hessian).ok())
                .unwrap_or(best);
        }
        let robot = self.hulls.posed(&self.panda.forward_kinematics(q));
        for p in self.points {
            let Ok(mut jet) = self.cdf.jet(p, q, hessian) else {
                continue;
            };
            if robot.contains(p) {
                jet = jet.negated();
            }
            if jet.distance < best.distance {
                best = jet;
            }
        }
        best
    }
}

impl<F: PointConfigField + ?Sized> ConfigDistanceField<ARM_JOINTS> for CdfCloud<'_, F> {
    fn distance_grad_hess_q(&self, q: &Q) -> (f64, Q, M) {
        let jet = self.nearest(q, true);
        (jet.distance, jet.grad, jet.hess)
    }

    fn distance_and_grad_q(&self, q: &Q) -> (f64, Q) {
        let jet = self.nearest(q, false);
        (jet.distance, jet.grad)
    }
}

/// "Nearest point first" (the paper's Fig. 13 curve "CDF nearest point") as a
/// `fields::ConfigDistanceField<7>`: the scene point nearest (Euclidean) to the robot's surface
/// samples is found in the cloud's k-d tree, and the field is asked there only, signed by the
/// hulls when it is unsigned. An approximation of [`CdfCloud`]'s minimum where another point
/// has the smaller configuration-space distance.
#[derive(Debug)]
pub struct CdfNearestFirst<'a, F: PointConfigField + ?Sized = Cdf> {
    /// The field.
    pub cdf: &'a F,
    /// The robot.
    pub panda: &'a Panda,
    /// Its pieces, for the signs of an unsigned field.
    pub hulls: &'a RobotHulls,
    /// The scene cloud with the robot's surface samples.
    pub cloud: &'a kinematics_panda::NearestFirstCloud,
}

impl<F: PointConfigField + ?Sized> Clone for CdfNearestFirst<'_, F> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<F: PointConfigField + ?Sized> Copy for CdfNearestFirst<'_, F> {}

impl<F: PointConfigField + ?Sized> CdfNearestFirst<'_, F> {
    fn jet(&self, q: &Q, hessian: bool) -> CdfJet {
        let poses = self.panda.forward_kinematics(q);
        let (k, _) = self.cloud.nearest(&poses);
        let p = &self.cloud.points()[k];
        let Ok(mut jet) = self.cdf.jet(p, q, hessian) else {
            return CdfJet::none();
        };
        if !self.cdf.is_signed() && self.hulls.posed(&poses).contains(p) {
            jet = jet.negated();
        }
        jet
    }
}

impl<F: PointConfigField + ?Sized> ConfigDistanceField<ARM_JOINTS> for CdfNearestFirst<'_, F> {
    fn distance_grad_hess_q(&self, q: &Q) -> (f64, Q, M) {
        let jet = self.jet(q, true);
        (jet.distance, jet.grad, jet.hess)
    }

    fn distance_and_grad_q(&self, q: &Q) -> (f64, Q) {
        let jet = self.jet(q, false);
        (jet.distance, jet.grad)
    }
}
