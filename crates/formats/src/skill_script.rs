//! The skill script's JSON (`docs/skill-script-format.md`): text to a `scene::SkillScript` of
//! this build's version and a script back to text. What the script refers to (the kitchen's
//! bodies, parts and joints, reachable waypoints) is checked where it is used
//! (`workcell::demos`).

use scene::{SKILL_FORMAT_VERSION, SceneError, SkillScript};

/// Reads a skill script. JSON that is not of the documented form (an unknown or missing
/// field) is `SceneError::Syntax` with the reader's line and column; another version is
/// `SceneError::Value` at `version`.
pub fn parse_skill_script(text: &str) -> Result<SkillScript, SceneError> {
    let script: SkillScript =
        serde_json::from_str(text).map_err(|e| SceneError::Syntax(e.to_string()))?;
    if script.version != SKILL_FORMAT_VERSION {
        return Err(SceneError::Value {
            at: "version".into(),
            problem: format!(
                "version {} is not this build's {SKILL_FORMAT_VERSION}",
                script.version
            ),
        });
    }
    Ok(script)
}

/// The script as JSON (pretty), which [`parse_skill_script`] reads back to the same script.
pub fn skill_script_json(script: &SkillScript) -> String {
    serde_json::to_string_pretty(script).expect("a skill script serialises")
}
