//! What can be wrong with a scene description.

/// Why a scene description is not a scene (each names the body, part or field at fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The text is not JSON of the documented form (unknown primitive, missing field, …):
    /// the reader's message with its line and column (`formats::scene`).
    #[error("not a scene description: {0}")]
    Syntax(String),
    /// A version this build does not read.
    #[error("scene format version {found} is not supported (this build reads version {supported})")]
    Version {
        /// The file's version.
        found: u32,
        /// The one this build reads.
        supported: u32,
    },
    /// Two bodies, or two parts of one body, share a name.
    #[error("the name `{name}` is used twice{}", if within.is_empty() { String::new() } else { format!(" in body `{within}`") })]
    DuplicateName {
        /// The repeated name.
        name: String,
        /// The body whose parts repeat it (empty for body names).
        within: String,
    },
    /// A body names a parent that does not exist, or the parents form a cycle.
    #[error("body `{body}`: {problem}")]
    Parent {
        /// The body.
        body: String,
        /// What is wrong.
        problem: String,
    },
    /// A number is not finite or out of its range (a size, a pose, a limit, an axis).
    #[error("{at}: {problem}")]
    Value {
        /// Where: `body/part.field`.
        at: String,
        /// What is wrong.
        problem: String,
    },
    /// A joint value asked for is unknown or outside the joint's limits.
    #[error("joint of body `{body}`: {problem}")]
    State {
        /// The body whose joint it is.
        body: String,
        /// What is wrong.
        problem: String,
    },
}
