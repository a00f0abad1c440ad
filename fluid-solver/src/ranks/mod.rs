//! The fluid on ranks: domain decomposition of the CPU fluid (`docs/ranks.md`).
//!
//! A [`Comm`] joins the ranks: its rank and size, an all-to-all exchange of byte buffers and the
//! reductions built on it. [`SingleRank`] is one rank alone; [`threads::ThreadComm`] runs the ranks as
//! threads of one process (the default build's tests of rank equality, no MPI needed);
//! `mpi::MpiComm` is an MPI job's (`--features mpi`).
//!
//! [`fluid::RankFluid`] is the CPU fluid on one rank of a decomposition (`sph_core::decomp`).

pub mod coupled;
pub mod driven;
pub mod fluid;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod threads;

/// Why a collective operation failed.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CommError {
    /// A rank ended (returned an error, panicked or was killed) while the others still needed it.
    #[error("rank {rank} has stopped; the run cannot go on without it")]
    PeerGone {
        /// The rank that stopped.
        rank: usize,
    },
    /// A buffer for each rank was expected.
    #[error("{got} send buffers for {size} ranks")]
    BufferCount {
        /// Buffers given.
        got: usize,
        /// Ranks.
        size: usize,
    },
    /// A message over the MPI count limit (2^31 - 1 bytes).
    #[error("{bytes} bytes in one exchange, over MPI's limit of 2^31 - 1")]
    TooLarge {
        /// The bytes.
        bytes: usize,
    },
    /// A reduction's operands differ in length between ranks (a programming error on some rank).
    #[error("rank {rank} sent {got} bytes to a reduction of {expected}")]
    Mismatch {
        /// The rank whose operand differs.
        rank: usize,
        /// Its bytes.
        got: usize,
        /// This rank's bytes.
        expected: usize,
    },
}

/// Checks that an all-to-all was given one buffer per rank.
pub(crate) fn check_buffers(got: usize, size: usize) -> Result<(), CommError> {
    if got == size {
        Ok(())
    } else {
        Err(CommError::BufferCount { got, size })
    }
}

/// A group of ranks. Every rank calls the same collective operations in the same order.
pub trait Comm {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Sends `send[r]` to each rank `r` (an empty buffer where there is nothing to send; `send[rank()]`
    /// comes back as it is) and returns what each rank sent to this one, indexed by the sender.
    fn all_to_all(&mut self, send: Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, CommError>;

    /// Every rank's `values` combined element by element with `op`, in rank order (so every rank gets
    /// the same bits, whatever the arrival order), left in `values`.
    fn all_reduce(&mut self, values: &mut [f64], op: fn(f64, f64) -> f64) -> Result<(), CommError> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let got = self.all_to_all(vec![bytes.clone(); self.size()])?;
        for (rank, b) in got.iter().enumerate() {
            if b.len() != bytes.len() {
                return Err(CommError::Mismatch {
                    rank,
                    got: b.len(),
                    expected: bytes.len(),
                });
            }
        }
        for (k, v) in values.iter_mut().enumerate() {
            let at = |b: &Vec<u8>| f64::from_le_bytes(b[8 * k..8 * k + 8].try_into().unwrap());
            *v = got[1..].iter().fold(at(&got[0]), |acc, b| op(acc, at(b)));
        }
        Ok(())
    }

    /// The element-wise maximum over the ranks (NaN wins: a blow-up anywhere is seen everywhere).
    fn all_reduce_max(&mut self, values: &mut [f64]) -> Result<(), CommError> {
        self.all_reduce(values, |a, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        })
    }

    /// The element-wise sum over the ranks, added in rank order.
    fn all_reduce_sum(&mut self, values: &mut [f64]) -> Result<(), CommError> {
        self.all_reduce(values, |a, b| a + b)
    }
}

/// One rank alone (a run without ranks).
#[derive(Clone, Copy, Debug, Default)]
pub struct SingleRank;

impl Comm for SingleRank {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn all_to_all(&mut self, send: Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, CommError> {
        check_buffers(send.len(), 1)?;
        Ok(send)
    }
}
