//! The counted work of a robot-field query: the arithmetic per evaluated piece, and the
//! tally a search keeps.

/// Arithmetic of moving a base-frame point into a link's frame
/// (`Isometry3::inverse_transform_point`, unit quaternion), by [`fields::FlopCount`]'s
/// convention: `x − t` (3), then the rotation by the conjugate as `nalgebra` writes it,
/// `t = 2 (v × p)` (6 + 3 + 3), `v × t` (9) and `s t + (v × t) + p` (9).
pub const TRANSFORM_FLOPS: u64 = 33;

/// Arithmetic of rotating a link-frame gradient back to the base frame (unit quaternion times
/// vector, as in [`TRANSFORM_FLOPS`] without the offset).
pub const ROTATE_FLOPS: u64 = 30;

/// Arithmetic of one link's lower bound at a link-frame point: the offset from the box (3), its
/// norm (5 and the square root, 1), the nearest box point's cell coordinates (6) and the cell's
/// minimum added (1).
pub const BOUND_FLOPS: u64 = 16;

/// Arithmetic of one link's sphere bound at a base-frame point: the offset from the centre
/// (3), its norm (5 and the square root, 1), the radius and the floor (2).
pub const SPHERE_FLOPS: u64 = 11;

/// Arithmetic of the ball about a run of points in the sequential cloud search: its box's
/// centre (6) and half its diagonal (3, the norm 5 and its square root 1, the half 1). The
/// comparisons that find the box are not arithmetic.
pub const BALL_FLOPS: u64 = 16;

/// Arithmetic of one piece's bound over such a ball: the offset between the centres (3), its
/// norm (5 and the square root, 1), both radii (2), the rounding allowance (5) and the floor
/// (1). An attached object's origin is moved to the base frame for it too (not counted).
pub const BLOCK_BOUND_FLOPS: u64 = 17;

/// Arithmetic of one joint's term of `∇_q Γ`: `x − o` (3), `z × (x − o)` (9), the dot product
/// with `∇_x Γ` (5).
pub const JOINT_GRADIENT_FLOPS: u64 = 17;

/// The work of one cloud search ([`RobotSdf::cloud_query_counted`]), counted as it ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CloudWork {
    /// Link bounds computed (each a transform and [`BOUND_FLOPS`]).
    pub bounds: u64,
    /// Sphere bounds computed ([`SPHERE_FLOPS`] each).
    pub spheres: u64,
    /// Sphere centres moved to the base frame, once per link and search ([`TRANSFORM_FLOPS`]
    /// each: a point transform).
    pub sphere_centres: u64,
    /// Balls built about runs of points ([`BALL_FLOPS`] each).
    pub blocks: u64,
    /// Bounds of a link's sphere or an attached object's ball over such a ball
    /// ([`BLOCK_BOUND_FLOPS`] each).
    pub block_bounds: u64,
    /// Link fields' values evaluated without their gradients, per link (the search's
    /// comparisons): a transform and the Bernstein field's value.
    pub values: [u64; crate::robot::MAX_LINKS],
    /// Link fields evaluated, per link (in the order of [`RobotSdf::links`]): a transform, the
    /// Bernstein field's value and gradient and the gradient's rotation.
    pub evaluations: [u64; crate::robot::MAX_LINKS],
    /// Attached objects' fields evaluated (of unknown cost: not in `arithmetic`).
    pub attached: u64,
    /// Joint terms of the chosen point's `∇_q Γ` ([`JOINT_GRADIENT_FLOPS`] each).
    pub joints: u64,
    /// All of it in [`fields::FlopCount`]'s convention, each Bernstein field counted inside
    /// its box ([`BernsteinSdf::flops`]; outside it adds a few operations): a lower bound.
    pub arithmetic: u64,
}

impl CloudWork {
    /// Link fields evaluated in all, with their gradients or not.
    pub fn link_evaluations(&self) -> u64 {
        self.evaluations.iter().chain(&self.values).sum()
    }

    /// The count as a [`fields::FlopCount`] (attached objects' fields as library calls).
    pub fn flops(&self) -> fields::FlopCount {
        fields::FlopCount {
            arithmetic: self.arithmetic,
            library_calls: self.attached,
        }
    }
}

/// What a search tells as it goes: the bounds it computes and the fields it evaluates.
pub(super) trait Tally {
    /// `n` link bounds computed.
    fn bounds(&mut self, n: usize);
    /// `n` sphere bounds computed.
    fn spheres(&mut self, n: usize);
    /// `n` sphere centres moved to the base frame.
    fn sphere_centres(&mut self, n: usize);
    /// `n` balls built about runs of points.
    fn blocks(&mut self, n: usize);
    /// `n` bounds of pieces over such balls.
    fn block_bounds(&mut self, n: usize);
    /// Link `k`'s field evaluated.
    fn link(&mut self, k: usize);
    /// Link `k`'s field's value evaluated, without the gradient.
    fn value(&mut self, k: usize);
    /// An attached object's field evaluated.
    fn attached(&mut self);
    /// One joint term of `∇_q Γ` computed.
    fn joint(&mut self);
}

/// No tally: the searches' plain entry points (compiled away).
impl Tally for () {
    #[inline(always)]
    fn bounds(&mut self, _: usize) {}
    #[inline(always)]
    fn spheres(&mut self, _: usize) {}
    #[inline(always)]
    fn sphere_centres(&mut self, _: usize) {}
    #[inline(always)]
    fn blocks(&mut self, _: usize) {}
    #[inline(always)]
    fn block_bounds(&mut self, _: usize) {}
    #[inline(always)]
    fn link(&mut self, _: usize) {}
    #[inline(always)]
    fn value(&mut self, _: usize) {}
    #[inline(always)]
    fn attached(&mut self) {}
    #[inline(always)]
    fn joint(&mut self) {}
}

impl Tally for CloudWork {
    fn bounds(&mut self, n: usize) {
        self.bounds += n as u64;
    }
    fn spheres(&mut self, n: usize) {
        self.spheres += n as u64;
    }
    fn sphere_centres(&mut self, n: usize) {
        self.sphere_centres += n as u64;
    }
    fn blocks(&mut self, n: usize) {
        self.blocks += n as u64;
    }
    fn block_bounds(&mut self, n: usize) {
        self.block_bounds += n as u64;
    }
    fn link(&mut self, k: usize) {
        self.evaluations[k] += 1;
    }
    fn value(&mut self, k: usize) {
        self.values[k] += 1;
    }
    fn attached(&mut self) {
        self.attached += 1;
    }
    fn joint(&mut self) {
        self.joints += 1;
    }
}
