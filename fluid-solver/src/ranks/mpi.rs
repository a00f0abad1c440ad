//! The ranks of an MPI job (`--features mpi`, rsmpi on the installed MPI library): the collective
//! operations of [`Comm`] as `MPI_Alltoall` (the byte counts) and `MPI_Alltoallv` (the bytes) on
//! `MPI_COMM_WORLD`. MPI's own error handler (fatal) ends the whole job on a failed call; the binary
//! ends it with `MPI_Abort` when a rank returns an error (`fluid-solver/src/launch.rs`), so that no
//! rank waits for ever in a collective that another has left.

use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::*;
use mpi::Count;

use super::{Comm, CommError};

/// `MPI_COMM_WORLD` of this process's MPI job (MPI initialized and finalized by the caller, which
/// holds the `mpi::environment::Universe`).
pub struct MpiComm {
    world: SimpleCommunicator,
}

impl MpiComm {
    /// The ranks of `world`.
    pub fn new(world: SimpleCommunicator) -> Self {
        Self { world }
    }
}

/// Offsets of consecutive parts of `counts` lengths.
fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |at, &c| {
            let d = *at;
            *at += c;
            Some(d)
        })
        .collect()
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn all_to_all(&mut self, send: Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, CommError> {
        let size = self.size();
        super::check_buffers(send.len(), size)?;
        let total: usize = send.iter().map(Vec::len).sum();
        // the spare byte below counts too
        if Count::try_from(total + 1).is_err() {
            return Err(CommError::TooLarge { bytes: total });
        }
        let counts: Vec<Count> = send.iter().map(|b| b.len() as Count).collect();
        let mut recv_counts = vec![0 as Count; size];
        self.world
            .all_to_all_into(&counts[..], &mut recv_counts[..]);
        let recv_total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        if Count::try_from(recv_total + 1).is_err() {
            return Err(CommError::TooLarge { bytes: recv_total });
        }
        // One spare byte at the end of each buffer (not counted): two empty buffers would share
        // the same dangling address, which MPI takes for an aliased send and receive buffer.
        let mut flat = send.concat();
        flat.push(0);
        let mut got = vec![0u8; recv_total + 1];
        let (displs, recv_displs) = (displacements(&counts), displacements(&recv_counts));
        {
            let out = Partition::new(&flat[..], &counts[..], &displs[..]);
            let mut into = PartitionMut::new(&mut got[..], &recv_counts[..], &recv_displs[..]);
            self.world.all_to_all_varcount_into(&out, &mut into);
        }
        Ok(recv_displs
            .iter()
            .zip(&recv_counts)
            .map(|(&d, &c)| got[d as usize..(d + c) as usize].to_vec())
            .collect())
    }
}
