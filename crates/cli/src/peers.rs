//! Where every rank of an MPI job runs (host and process id), known to rank 0 from the
//! start, so that when the launcher ends the job because a rank died, rank 0 can say which.
//!
//! Open MPI (4.1, without ULFM) reports no failed peer to the survivors: a rank blocked in a
//! collective with a dead one waits until the launcher's daemon ends it (SIGTERM, then
//! SIGKILL a second later). What rank 0 can see then is its own host's processes: a peer
//! whose process is gone (or a zombie) is the one that died. A peer on another host cannot
//! be seen from here; rank 0 then says which hosts it could not look at.

use std::ffi::CStr;

/// One rank's place: its host's name and its process id.
#[derive(Clone, Debug, PartialEq)]
pub struct Place {
    pub host: String,
    pub pid: u32,
}

/// This process's place, as bytes for the start's gather (pid as u32 LE, then the host).
pub fn here() -> Vec<u8> {
    [
        &std::process::id().to_le_bytes()[..],
        host_name().as_bytes(),
    ]
    .concat()
}

/// Every rank's place from the start's gather (in rank order); None for malformed bytes.
pub fn decode(all: &[Vec<u8>]) -> Option<Vec<Place>> {
    all.iter()
        .map(|b| {
            let pid = u32::from_le_bytes(b.get(..4)?.try_into().ok()?);
            let host = String::from_utf8_lossy(&b[4..]).into_owned();
            Some(Place { host, pid })
        })
        .collect()
}

/// What rank 0 finds of its peers when the job is being ended: the ranks on its own host
/// whose process is gone, and the hosts it cannot look at.
#[derive(Debug, PartialEq)]
pub struct Survey {
    pub gone: Vec<usize>,
    pub unseen_hosts: Vec<String>,
}

/// Surveys `places` (rank order; rank 0 is this process) with `alive` saying whether a
/// process of this host still runs.
pub fn survey(places: &[Place], alive: impl Fn(u32) -> bool) -> Survey {
    let me = &places[0].host;
    let mut gone = Vec::new();
    let mut unseen_hosts: Vec<String> = Vec::new();
    for (rank, p) in places.iter().enumerate().skip(1) {
        if &p.host != me {
            if !unseen_hosts.contains(&p.host) {
                unseen_hosts.push(p.host.clone());
            }
        } else if !alive(p.pid) {
            gone.push(rank);
        }
    }
    Survey { gone, unseen_hosts }
}

impl Survey {
    /// The one line naming the rank that died (the lowest, and how many more), or None when
    /// none on this host did.
    pub fn line(&self, places: &[Place]) -> Option<String> {
        let &first = self.gone.first()?;
        let more = match self.gone.len() - 1 {
            0 => String::new(),
            n => format!(" (and {n} more rank{})", if n == 1 { "" } else { "s" }),
        };
        let p = &places[first];
        Some(format!(
            "rank {first}: its process (pid {} on {}) ended before the job finished{more}; \
             mpirun ended the other ranks",
            p.pid, p.host
        ))
    }
}

/// Whether process `pid` of this host still runs: it exists and is not a zombie (a dead
/// child its launcher has not yet reaped).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the command name's closing parenthesis.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.trim_start().chars().next())
            .is_none_or(|state| !matches!(state, 'Z' | 'X')),
        Err(_) if std::path::Path::new("/proc/self/stat").exists() => false,
        // No /proc: ask the kernel whether the pid exists.
        // SAFETY: kill with signal 0 sends nothing; it only checks the pid.
        Err(_) => unsafe { libc::kill(pid as libc::pid_t, 0) == 0 },
    }
}

fn host_name() -> String {
    let mut buf = [0 as libc::c_char; 256];
    // SAFETY: the buffer is writable for its length; gethostname NUL-terminates within it
    // on success (the last byte is kept 0 for the truncated case).
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr(), buf.len() - 1) } == 0;
    if !ok {
        return String::from("?");
    }
    // SAFETY: buf ends in a NUL (its last byte was never written).
    unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(host: &str, pid: u32) -> Place {
        Place {
            host: host.into(),
            pid,
        }
    }

    #[test]
    fn names_the_gone_rank_of_this_host_only() {
        let places = vec![
            at("a", 10),
            at("a", 11),
            at("b", 12),
            at("a", 13),
            at("c", 14),
        ];
        let s = survey(&places, |pid| pid != 13);
        assert_eq!(s.gone, vec![3]);
        assert_eq!(s.unseen_hosts, vec!["b".to_string(), "c".to_string()]);
        let line = s.line(&places).unwrap();
        assert!(
            line.starts_with("rank 3: its process (pid 13 on a)"),
            "{line}"
        );
        let none = survey(&places, |_| true);
        assert_eq!(none.line(&places), None);
        let two = survey(&places, |pid| pid == 10);
        assert!(two.line(&places).unwrap().contains("rank 1:"));
        assert!(two.line(&places).unwrap().contains("(and 1 more rank)"));
    }

    #[test]
    fn places_read_back() {
        let all = vec![here(), [&7u32.to_le_bytes()[..], b"node-2"].concat()];
        let p = decode(&all).unwrap();
        assert_eq!(p[0].pid, std::process::id());
        assert_eq!(p[1], at("node-2", 7));
        assert!(decode(&[vec![1, 2]]).is_none());
    }

    #[test]
    fn this_process_is_alive_and_a_reaped_child_is_not() {
        assert!(alive(std::process::id()));
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        assert!(!alive(pid));
    }
}
