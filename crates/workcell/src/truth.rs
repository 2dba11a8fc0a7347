//! Ground truth: the exact signed distance between the robot (its hulls and what it holds)
//! and the scene's parts, `Γ_true`.

use kinematics_panda::{Clearance, LinkId, Obstacles, Piece, PosedRobot};
use scene::{PartRef, PosedScene, Scene};

use crate::error::WorkcellError;

/// A posed scene as obstacles for the robot's moving pieces. Links that never move (the
/// base, `panda_link0`) are left out: their clearance is a constant of the layout (the
/// kitchen's pedestal stops 1 cm below the base), not something a motion can change.
#[derive(Debug, Clone)]
pub struct SceneTruth {
    obstacles: Obstacles,
    names: Vec<(String, String)>,
    fixed: Vec<LinkId>,
}

impl SceneTruth {
    /// `posed` (a pose of `scene`) as obstacles for every piece but the `fixed` links.
    pub fn new(scene: &Scene, posed: &PosedScene, fixed: &[LinkId]) -> Result<Self, WorkcellError> {
        let names: Vec<(String, String)> = scene
            .bodies()
            .iter()
            .flat_map(|b| b.parts.iter().map(|p| (b.name.clone(), p.name.clone())))
            .collect();
        if names.len() != posed.parts().len() {
            return Err(WorkcellError::Mismatch(format!(
                "the scene has {} parts, the posed scene {}",
                names.len(),
                posed.parts().len()
            )));
        }
        let obstacles = Obstacles::new(posed.parry_shapes())?;
        Ok(Self {
            obstacles,
            names,
            fixed: fixed.to_vec(),
        })
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// The index of the part `body/part` among the obstacles.
    pub fn find(&self, body: &str, part: &str) -> Result<usize, WorkcellError> {
        self.names
            .iter()
            .position(|(b, p)| b == body && p == part)
            .ok_or_else(|| WorkcellError::UnknownPart(format!("{body}/{part}")))
    }

    /// `(body, part)` of obstacle `k`.
    pub fn name(&self, k: usize) -> (&str, &str) {
        let (b, p) = &self.names[k];
        (b, p)
    }

    /// `Γ_true` at the robot's pose: the nearest pair of robot piece and scene part with their
    /// signed distance (negative: the penetration depth); `None` for an empty scene.
    pub fn clearance(&self, robot: &PosedRobot) -> Option<Clearance> {
        robot.clearance(
            &self.obstacles,
            |piece, _| matches!(piece, Piece::Link(l) if self.fixed.contains(&l)),
        )
    }

    /// [`SceneTruth::clearance`] without the obstacles `skip` (indices, e.g. from
    /// [`SceneTruth::indices`]: the parts a skill touches on purpose).
    pub fn clearance_except(&self, robot: &PosedRobot, skip: &[usize]) -> Option<Clearance> {
        robot.clearance(&self.obstacles, |piece, k| {
            skip.contains(&k) || matches!(piece, Piece::Link(l) if self.fixed.contains(&l))
        })
    }

    /// The obstacle indices of `refs` (part `*`: every part of the body); an error names a
    /// part or body the scene does not have.
    pub fn indices(&self, refs: &[PartRef]) -> Result<Vec<usize>, WorkcellError> {
        let mut out = Vec::new();
        for r in refs {
            if r.part == "*" {
                let before = out.len();
                out.extend((0..self.names.len()).filter(|&k| self.names[k].0 == r.body));
                if out.len() == before {
                    return Err(WorkcellError::UnknownPart(format!("{}/*", r.body)));
                }
            } else {
                out.push(self.find(&r.body, &r.part)?);
            }
        }
        Ok(out)
    }
}
