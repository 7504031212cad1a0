//! The error type of the nonlinear graph back end (factors, optimizers, file I/O).

use thiserror::Error;

use crate::key::Key;

/// Everything that can go wrong while building, reading, writing or optimizing a graph.
///
/// Each variant names what it is about: the edge and its file line, the variable, the
/// matrix that is not positive definite.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GraphError {
    /// A line of an input file could not be used: `FILE:LINE: reason`.
    #[error("{file}:{line}: {kind}")]
    Parse {
        /// The file (as given by the caller).
        file: String,
        /// 1-based line number (one past the last line for errors about the whole file).
        line: usize,
        /// What is wrong with the line.
        kind: ParseErrorKind,
    },
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The path involved.
        path: String,
        /// The operating-system error.
        reason: String,
    },
    /// An information (or covariance) matrix is not symmetric positive definite.
    #[error("{what}: information matrix is not positive definite ({detail})")]
    NotPositiveDefinite {
        /// Which factor / matrix.
        what: String,
        /// Extra detail (the failing pivot).
        detail: String,
    },
    /// A number that must be finite is not.
    #[error("{what} is not finite ({value})")]
    NonFinite {
        /// The quantity.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// A factor refers to a variable that has no value.
    #[error("variable {key} is used by a factor but has no initial value")]
    MissingValue {
        /// The variable.
        key: Key,
    },
    /// The least-squares problem does not determine a variable (no factor constrains it,
    /// or its block of the Hessian is singular).
    #[error("indeterminate system: variable {key} is not determined by the factors ({reason})")]
    Indeterminate {
        /// The variable that is not determined.
        key: Key,
        /// Why.
        reason: String,
    },
    /// A graph element cannot be written in the requested file format.
    #[error("cannot write {what} in {format} format")]
    Unrepresentable {
        /// The element.
        what: String,
        /// The file format.
        format: &'static str,
    },
    /// An invalid option or parameter value.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A model, control, step or observation refused by `slam-core` (`what` says which).
    #[error("{what}: {source}")]
    Core {
        /// What was refused, e.g. "motion model", "observation".
        what: &'static str,
        /// Why.
        #[source]
        source: slam_core::CoreError,
    },
    /// The association strategy failed.
    #[error("association: {0}")]
    Association(#[from] slam_assoc::AssocError),
    /// A resumed front end was handed an associator that is not the strategy of its state
    /// file.
    #[error("state file: {0}")]
    ResumedAssociator(#[source] slam_assoc::AssocError),
    /// The sparse linear algebra back end failed for a reason other than definiteness.
    #[error("sparse linear algebra: {0}")]
    Sparse(String),
}

/// What is wrong with a line of a graph file (the `reason` of [`GraphError::Parse`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParseErrorKind {
    /// The line is longer than the readers accept (see [`crate::io::MAX_LINE_BYTES`]).
    #[error("line is longer than {limit} bytes")]
    LineTooLong {
        /// The cap, bytes.
        limit: usize,
    },
    /// The line is not UTF-8 text.
    #[error("line is not valid UTF-8")]
    NotUtf8,
    /// A record has the wrong number of values after its tag.
    #[error("{tag} needs {expected} values, found {found}")]
    FieldCount {
        /// The record's tag.
        tag: String,
        /// How many values the tag takes.
        expected: usize,
        /// How many the line has.
        found: usize,
    },
    /// A field that must be a number is not one.
    #[error("field {field} `{text}` is not a number")]
    NotANumber {
        /// 1-based field index after the tag.
        field: usize,
        /// The field's text.
        text: String,
    },
    /// A number field is NaN or infinite.
    #[error("field {field} `{text}` is not finite")]
    NotFinite {
        /// 1-based field index after the tag.
        field: usize,
        /// The field's text.
        text: String,
    },
    /// A field that must be a vertex id is not a non-negative integer below 2^64.
    #[error("field {field} `{text}` is not a vertex id")]
    NotAnId {
        /// 1-based field index after the tag.
        field: usize,
        /// The field's text.
        text: String,
    },
    /// A second vertex line for an id (g2o poses and landmarks share one id space).
    #[error("duplicate vertex {id}")]
    DuplicateVertex {
        /// The vertex id.
        id: u64,
    },
    /// A record names a vertex that no vertex line defines and that no chain of edges
    /// from a defined vertex reaches, so it has no initial value.
    #[error("vertex {id} is not defined and no chain of edges from a defined vertex reaches it")]
    MissingVertex {
        /// The vertex id.
        id: u64,
    },
    /// An information matrix (or its square root) is not positive definite.
    #[error("information matrix is not positive definite ({detail})")]
    NotPositiveDefinite {
        /// The failing pivot or diagonal entry.
        detail: String,
    },
    /// Composing the edges to initialise a vertex overflowed to a non-finite value.
    #[error("vertex {id} composed from the edges is not finite (coordinates overflow)")]
    ComposedNotFinite {
        /// The vertex id.
        id: u64,
    },
    /// The record is well formed but its factor is rejected (the factor's own error).
    #[error("{0}")]
    Factor(String),
    /// A record of one dimension in a file whose first record had the other (2-D and 3-D
    /// graphs cannot be mixed in one file).
    #[error(
        "{tag} is a {dim}-D record, but the file started with {first_dim}-D records ({first_tag} at line {first_line}); a file holds one kind"
    )]
    MixedDimensions {
        /// This record's tag.
        tag: String,
        /// Its dimension.
        dim: u8,
        /// The first record's tag.
        first_tag: String,
        /// The first record's dimension.
        first_dim: u8,
        /// The first record's line.
        first_line: usize,
    },
    /// A record refers to a parameter block (g2o `PARAMS_SE3OFFSET`) that no line defines.
    #[error("parameter {id} is not defined by a PARAMS_SE3OFFSET line before it")]
    MissingParameter {
        /// The parameter id.
        id: u64,
    },
    /// An edge names a vertex id as one kind of variable (a landmark, say) while the vertex
    /// line of that id defines another (a pose).
    #[error("{used} names vertex {id}, but the vertex line at line {vertex_line} defines another kind of variable")]
    WrongVertexKind {
        /// The variable as the edge uses it (e.g. `landmark 7`).
        used: String,
        /// The vertex id.
        id: u64,
        /// The line of its vertex.
        vertex_line: usize,
    },
    /// The file has records, but none with a tag this format reads.
    #[error("no record this format reads; unsupported tags: {tags}")]
    OnlyUnsupported {
        /// The tags found, each with its first line and count.
        tags: String,
    },
    /// The file has no vertex or edge records at all.
    #[error("no vertex or edge records")]
    Empty,
}

/// Result alias for the graph back end.
pub type Result<T> = std::result::Result<T, GraphError>;
