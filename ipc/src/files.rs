//! The files iceoryx2 keeps for a file prefix, and private prefixes whose files can be removed
//! once every process using them is gone.
//!
//! After a clean shutdown iceoryx2 0.10 leaves one `<prefix><hash>_node.0_10_0.global_mgmt`
//! file in `/dev/shm` per prefix (and node and service folders under `/tmp/iceoryx2` while
//! processes live). A process that starts its own server and planner (`rulesim run`, the
//! batch's pairs) gives them a private prefix and removes its files when both have exited, so
//! nothing stays behind.

use std::path::Path;
use std::sync::atomic::{AtomicU32, Ordering};

/// Where iceoryx2 keeps shared memory (its Linux default).
pub const SHM_DIR: &str = "/dev/shm";
/// Where iceoryx2 keeps node and service files (its default root path).
pub const IOX_DIR: &str = "/tmp/iceoryx2";

/// A prefix no other process uses: `rs<tag><pid hex>x<n>_` (`n` counts up per process).
pub fn private_prefix(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    format!("rs{tag}{:x}x{n}_", std::process::id())
}

/// Removes every file and folder named `prefix…` in [`SHM_DIR`] and under [`IOX_DIR`] (node
/// folders that become empty go too); returns how many entries went. Call it only when no
/// process uses the prefix any more.
pub fn remove_prefix_files(prefix: &str) -> usize {
    if prefix.is_empty() {
        return 0;
    }
    remove_prefixed(Path::new(SHM_DIR), prefix) + remove_prefixed(Path::new(IOX_DIR), prefix)
}

/// Removes the files of private prefixes `rs<tag><pid hex>x<n>_` (see [`private_prefix`])
/// whose process is gone: a process that was killed could not remove its own. A prefix whose
/// pid is alive (this process's, or a reused one) is left alone. Returns how many entries went.
pub fn remove_stale_private_prefixes(tag: &str) -> usize {
    let head = format!("rs{tag}");
    let mut stale = std::collections::BTreeSet::new();
    for e in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(&head) else {
            continue;
        };
        let Some((pid, tail)) = rest.split_once('x') else {
            continue;
        };
        let Some((n, _)) = tail.split_once('_') else {
            continue;
        };
        let (Ok(pid), true) = (
            u32::from_str_radix(pid, 16),
            !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()),
        ) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            stale.insert(format!("{head}{pid:x}x{n}_"));
        }
    }
    stale.iter().map(|p| remove_prefix_files(p)).sum()
}

fn remove_prefixed(dir: &Path, prefix: &str) -> usize {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in rd.flatten() {
        let p = e.path();
        let named = e.file_name().to_string_lossy().starts_with(prefix);
        if p.is_dir() && !p.is_symlink() {
            if named {
                removed += usize::from(std::fs::remove_dir_all(&p).is_ok());
            } else {
                let inner = remove_prefixed(&p, prefix);
                if inner > 0 {
                    removed += inner;
                    // a folder emptied that way (iceoryx2 names node folders by node id) goes
                    let _ = std::fs::remove_dir(&p);
                }
            }
        } else if named {
            removed += usize::from(std::fs::remove_file(&p).is_ok());
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn private_prefixes_differ_and_only_their_files_go() {
        let a = private_prefix("t");
        let b = private_prefix("t");
        assert_ne!(a, b);
        assert!(a.starts_with("rst") && a.ends_with('_'), "{a}");
        let dir = std::env::temp_dir().join(format!("{a}files-test"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("node1")).unwrap();
        std::fs::write(dir.join(format!("{a}x.data")), b"1").unwrap();
        std::fs::write(dir.join(format!("{b}x.data")), b"1").unwrap();
        std::fs::write(dir.join("node1").join(format!("{a}n")), b"1").unwrap();
        assert_eq!(remove_prefixed(&dir, &a), 2);
        assert!(
            dir.join(format!("{b}x.data")).exists(),
            "another prefix stays"
        );
        assert!(!dir.join("node1").exists(), "an emptied node folder goes");
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            remove_prefix_files(""),
            0,
            "an empty prefix removes nothing"
        );
    }

    /// Files of a prefix whose process is gone go; this process's stay.
    #[test]
    fn stale_private_prefixes_are_removed_live_ones_kept() {
        // no pid is this large (pid_max is at most 2^22): a process that is gone
        let dead = format!("{SHM_DIR}/rsz7ffffffex3_unit-test.data");
        let live = format!("{SHM_DIR}/{}unit-test.data", private_prefix("z"));
        std::fs::write(&dead, b"1").unwrap();
        std::fs::write(&live, b"1").unwrap();
        assert_eq!(remove_stale_private_prefixes("z"), 1);
        assert!(!Path::new(&dead).exists());
        assert!(Path::new(&live).exists(), "this process's prefix stays");
        std::fs::remove_file(&live).unwrap();
    }
}
