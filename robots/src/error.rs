//! Errors of the robot layer.

use thiserror::Error;

/// What went wrong when building or querying a robot model.
///
/// These are errors in the *input* (a broken URDF, a configuration of the wrong length, a NaN, a
/// pose no solution reaches); every message says what is wrong and what to do about it.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RobotError {
    /// The URDF text could not be parsed.
    #[error("the URDF could not be parsed: {message}; check that it is well-formed XML with <robot>, <link> and <joint> elements")]
    UrdfParse {
        /// The parser's message.
        message: String,
    },
    /// A link named by the caller or by a joint does not exist in the URDF.
    #[error("link '{link}' is not in the URDF; the links are: {available}")]
    MissingLink {
        /// The missing link's name.
        link: String,
        /// The links the URDF does have, comma-separated.
        available: String,
    },
    /// A link is the child of more than one joint, or the joints form a cycle.
    #[error("link '{link}' is reached by more than one joint (the joints form a loop); a URDF must be a tree")]
    Loop {
        /// The link reached twice.
        link: String,
    },
    /// There is no chain of joints from the base link to the tip link.
    #[error("there is no chain of joints from '{base}' down to '{tip}'; pick a tip link below the base link")]
    NoPath {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint type bomp cannot model in a serial chain.
    #[error("joint '{joint}' has type {kind}, which bomp does not support; use revolute, continuous, prismatic or fixed joints")]
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A joint's axis is zero or not finite.
    #[error("joint '{joint}' has an invalid axis {axis:?}; give a non-zero finite axis")]
    BadAxis {
        /// The joint's name.
        joint: String,
        /// The axis as written.
        axis: [f64; 3],
    },
    /// A configuration or vector has the wrong length.
    #[error("{what} has {got} values but the robot has {expected} joints")]
    WrongLength {
        /// What was passed (`"q"`, `"limits.velocity"`, …).
        what: &'static str,
        /// The robot's number of joints.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A value is NaN or infinite where a finite number is required.
    #[error("{what}[{index}] is {value}, but it must be a finite number")]
    NonFinite {
        /// What was passed.
        what: &'static str,
        /// The offending index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A link index is out of range.
    #[error("link index {index} is out of range: the chain has {count} links")]
    LinkIndex {
        /// The index given.
        index: usize,
        /// The number of links.
        count: usize,
    },
    /// Joint limits are inconsistent (min above max, or a non-positive rate limit).
    #[error("invalid limits for joint {joint}: {message}")]
    BadLimits {
        /// Joint index.
        joint: usize,
        /// What is wrong.
        message: String,
    },
    /// No joint configuration reaches the requested pose.
    #[error("the pose is out of reach: {reason}; move the target closer to the robot or change the tool orientation")]
    Unreachable {
        /// Why (which step of the inverse kinematics failed).
        reason: String,
    },
    /// A workcell or tool description is invalid.
    #[error("invalid robot configuration: {message}")]
    Config {
        /// What is wrong and where.
        message: String,
    },
}
