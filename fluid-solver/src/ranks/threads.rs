//! Ranks as threads of one process, joined by channels: the same collective operations as MPI's, so
//! the decomposition is tested (rank equality, migration, rebalancing) in the default build.

use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver, Sender};

use super::{Comm, CommError};

/// What a rank sends another.
enum Msg {
    /// One all-to-all's buffer.
    Data(Vec<u8>),
    /// The sender has stopped (its communicator was dropped, on return or on a panic).
    Gone,
}

/// One rank of a group made by [`ThreadComm::group`]; move each into its own thread.
pub struct ThreadComm {
    rank: usize,
    to: Vec<Sender<(usize, Msg)>>,
    from: Receiver<(usize, Msg)>,
    /// Buffers that arrived ahead of the operation they belong to, by sender (a rank may run one
    /// operation ahead of a slower one).
    pending: Vec<VecDeque<Vec<u8>>>,
    /// Senders known to have stopped.
    gone: Vec<bool>,
}

impl ThreadComm {
    /// `size` joined ranks, rank `r` at index `r`.
    pub fn group(size: usize) -> Vec<ThreadComm> {
        let (tx, rx): (Vec<_>, Vec<_>) = (0..size).map(|_| channel()).unzip();
        rx.into_iter()
            .enumerate()
            .map(|(rank, from)| ThreadComm {
                rank,
                to: tx.clone(),
                from,
                pending: vec![VecDeque::new(); size],
                gone: vec![false; size],
            })
            .collect()
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.to.len()
    }

    fn all_to_all(&mut self, send: Vec<Vec<u8>>) -> Result<Vec<Vec<u8>>, CommError> {
        let size = self.size();
        super::check_buffers(send.len(), size)?;
        let mut out = vec![Vec::new(); size];
        for (r, buf) in send.into_iter().enumerate() {
            if r == self.rank {
                out[r] = buf;
            } else if self.to[r].send((self.rank, Msg::Data(buf))).is_err() {
                return Err(CommError::PeerGone { rank: r });
            }
        }
        for (r, slot) in out.iter_mut().enumerate() {
            if r == self.rank {
                continue;
            }
            while self.pending[r].is_empty() {
                if self.gone[r] {
                    return Err(CommError::PeerGone { rank: r });
                }
                match self.from.recv() {
                    Ok((src, Msg::Data(b))) => self.pending[src].push_back(b),
                    Ok((src, Msg::Gone)) => self.gone[src] = true,
                    // every sender dropped: cannot happen while this rank holds its own
                    Err(_) => return Err(CommError::PeerGone { rank: r }),
                }
            }
            *slot = self.pending[r].pop_front().expect("a buffer is pending");
        }
        Ok(out)
    }
}

impl Drop for ThreadComm {
    /// Tells the other ranks this one has stopped, so that none waits for it for ever.
    fn drop(&mut self) {
        for (r, tx) in self.to.iter().enumerate() {
            if r != self.rank {
                let _ = tx.send((self.rank, Msg::Gone));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every rank receives what each other rank addressed to it, by sender, and reductions give every
    /// rank the same result (the sum in rank order; NaN wins the maximum).
    #[test]
    fn exchange_and_reductions() {
        let n = 3;
        let handles: Vec<_> = ThreadComm::group(n)
            .into_iter()
            .map(|mut c| {
                std::thread::spawn(move || {
                    let me = c.rank();
                    for round in 0..5u8 {
                        let send = (0..n).map(|r| vec![me as u8, r as u8, round]).collect();
                        let got = c.all_to_all(send).unwrap();
                        for (src, b) in got.iter().enumerate() {
                            assert_eq!(b, &vec![src as u8, me as u8, round]);
                        }
                    }
                    let mut v = [me as f64, 1.0];
                    c.all_reduce_sum(&mut v).unwrap();
                    assert_eq!(v, [3.0, 3.0]);
                    let mut v = [me as f64, if me == 1 { f64::NAN } else { 0.0 }];
                    c.all_reduce_max(&mut v).unwrap();
                    assert_eq!(v[0], 2.0);
                    assert!(v[1].is_nan());
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    }

    /// A rank that stops makes the others' next operation fail with its number instead of hanging.
    #[test]
    fn a_stopped_rank_is_reported() {
        let mut group = ThreadComm::group(2);
        let mut alive = group.remove(0);
        drop(group);
        let err = alive.all_to_all(vec![Vec::new(), Vec::new()]).unwrap_err();
        assert_eq!(err, CommError::PeerGone { rank: 1 });
    }
}
