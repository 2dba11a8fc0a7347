//! The scene description's JSON (`docs/scene-format.md`): text to a validated `scene::Scene`
//! and a description back to text.

use scene::{Scene, SceneError, SceneSpec};

/// Reads and validates a scene description. JSON that is not of the documented form (an
/// unknown primitive or field, a missing one) is `SceneError::Syntax` with the reader's line
/// and column; the rest is `Scene::from_spec`'s validation.
pub fn parse_scene(text: &str) -> Result<Scene, SceneError> {
    let spec: SceneSpec =
        serde_json::from_str(text).map_err(|e| SceneError::Syntax(e.to_string()))?;
    Scene::from_spec(spec)
}

/// The description as JSON (pretty), which [`parse_scene`] reads back to the same scene.
pub fn scene_json(spec: &SceneSpec) -> String {
    serde_json::to_string_pretty(spec).expect("a scene description serialises")
}
