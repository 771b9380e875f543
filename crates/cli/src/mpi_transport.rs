//! The rounds' transport over MPI (rsmpi on the system's Open MPI or MPICH): a gather of
//! byte strings to rank 0 (sizes, then the bytes) and a broadcast from it, on the world
//! communicator.

use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};
use pofvol::distributed::exchange::Transport;

/// Starts MPI: the universe (MPI ends when it is dropped) and the transport. Rounds run on
/// whichever thread the command's pool uses, one at a time: serialized threading.
pub fn start() -> Option<(mpi::environment::Universe, Mpi)> {
    let (universe, _) = mpi::initialize_with_threading(Threading::Serialized)?;
    let world = universe.world();
    let t = Mpi {
        rank: world.rank() as usize,
        size: world.size() as usize,
    };
    Some((universe, t))
}

/// The world communicator's ranks.
pub struct Mpi {
    rank: usize,
    size: usize,
}

impl Transport for Mpi {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let world = SimpleCommunicator::world();
        let root = world.process_at_rank(0);
        let n = Count::try_from(mine.len()).expect("a round's message under 2 GiB");
        if self.rank != 0 {
            root.gather_into(&n);
            root.gather_varcount_into(mine);
            return Vec::new();
        }
        let mut counts = vec![0 as Count; self.size];
        root.gather_into_root(&n, &mut counts[..]);
        let displs: Vec<Count> = counts
            .iter()
            .scan(0 as Count, |at, &c| {
                let d = *at;
                *at = at.checked_add(c).expect("a round's messages under 2 GiB");
                Some(d)
            })
            .collect();
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0u8; total];
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            root.gather_varcount_into_root(mine, &mut part);
        }
        counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| buf[d as usize..(d + c) as usize].to_vec())
            .collect()
    }

    fn broadcast(&self, bytes: &[u8]) -> Vec<u8> {
        let world = SimpleCommunicator::world();
        let root = world.process_at_rank(0);
        let mut n = bytes.len() as u64;
        root.broadcast_into(&mut n);
        let mut buf = if self.rank == 0 {
            bytes.to_vec()
        } else {
            vec![0u8; n as usize]
        };
        if n > 0 {
            root.broadcast_into(&mut buf[..]);
        }
        buf
    }
}
