//! How a command fails, and the exit status of each kind of failure.
//!
//! | status | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | an error: bad input, a refused step, a failed write (the message names what and where) |
//! | 2 | a usage error: an unknown flag, a value out of its range (clap's status) |
//! | 3 | the optimizer stopped before convergence (its iteration cap, the damping limit, GNC's outer cap); the outputs are written, and `--allow-unconverged` makes this a success |

/// Why a command failed.
#[derive(Debug)]
pub enum Failure {
    /// An error, with the message to print: exit status [`Failure::ERROR`].
    Error(String),
    /// The optimizer did not converge (why, with the figures): exit status
    /// [`Failure::NOT_CONVERGED`].
    NotConverged(String),
}

impl Failure {
    /// Exit status of [`Failure::Error`].
    pub const ERROR: u8 = 1;
    /// Exit status of [`Failure::NotConverged`].
    pub const NOT_CONVERGED: u8 = 3;

    /// The process exit status of this failure.
    pub fn status(&self) -> u8 {
        match self {
            Failure::Error(_) => Self::ERROR,
            Failure::NotConverged(_) => Self::NOT_CONVERGED,
        }
    }
}

impl From<String> for Failure {
    fn from(message: String) -> Self {
        Failure::Error(message)
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Error(message) => write!(f, "{message}"),
            Failure::NotConverged(why) => write!(
                f,
                "not converged: {why} (exit status {}; --allow-unconverged accepts the result)",
                Self::NOT_CONVERGED
            ),
        }
    }
}
