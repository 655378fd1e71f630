//! File helpers every command shares: crash-safe atomic writes (a uniquely named temporary file,
//! fsync, rename, fsync of the folder), appends, JSON reads whose errors name the file, and the
//! test hooks that make the disk look full or the process die in the middle of a write.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::Context;

/// The full-disk test hook: with `QE_TEST_DISK_FULL_AFTER_BYTES=N` in the environment, this
/// process's writes of results (atomic writes and appends) stop after N bytes in all and fail as
/// on a full disk, leaving what a full disk leaves (the bytes that fitted). The tests use it to
/// check that no kind of write loses what was written before it.
pub const DISK_FULL_AFTER_BYTES: &str = "QE_TEST_DISK_FULL_AFTER_BYTES";

/// The crash test hook: with `QE_TEST_CRASH_AFTER_BYTES=N`, the process writes N bytes in all
/// and then exits with status [`CRASHED`] in the middle of the write that would go past them, as
/// a kill at that byte would stop it (no destructor runs, nothing more is written, no error is
/// reported; an exit rather than an abort, so that no core file is left). The crash tests use it
/// to stop a run inside each kind of write.
pub const CRASH_AFTER_BYTES: &str = "QE_TEST_CRASH_AFTER_BYTES";

/// The exit status of a process stopped by the crash test hook.
pub const CRASHED: i32 = 86;

/// What the test hook does once its bytes are written.
#[derive(Clone, Copy, Debug)]
enum Fault {
    DiskFull,
    Crash,
}

/// The test hook, if one is set: the bytes left before it strikes, and what it does then; an
/// error if its variable is not a byte count or both are set.
fn hook() -> std::io::Result<Option<(&'static AtomicU64, Fault)>> {
    static HOOK: OnceLock<Result<Option<(AtomicU64, Fault)>, String>> = OnceLock::new();
    let hook = HOOK.get_or_init(|| {
        let read = |name: &str, fault: Fault| {
            std::env::var(name).ok().map(|value| {
                value
                    .parse()
                    .map(|bytes| (AtomicU64::new(bytes), fault))
                    .map_err(|_| format!("{name}={value:?} is not a byte count"))
            })
        };
        match (
            read(DISK_FULL_AFTER_BYTES, Fault::DiskFull),
            read(CRASH_AFTER_BYTES, Fault::Crash),
        ) {
            (Some(_), Some(_)) => Err(format!("set {DISK_FULL_AFTER_BYTES} or {CRASH_AFTER_BYTES}, not both")),
            (Some(h), None) | (None, Some(h)) => h.map(Some),
            (None, None) => Ok(None),
        }
    });
    hook.as_ref()
        .map(|h| h.as_ref().map(|(room, fault)| (room, *fault)))
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.clone()))
}

/// `file.write_all(bytes)`, through the test hook.
fn write_all(file: &mut File, bytes: &[u8]) -> std::io::Result<()> {
    let Some((room, fault)) = hook()? else {
        return file.write_all(bytes);
    };
    let before = room
        .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |r| {
            Some(r.saturating_sub(bytes.len() as u64))
        })
        .unwrap_or(0);
    let fits = before.min(bytes.len() as u64) as usize;
    file.write_all(&bytes[..fits])?;
    if fits < bytes.len() {
        match fault {
            Fault::DiskFull => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::StorageFull,
                    format!("no space left on device (the test hook {DISK_FULL_AFTER_BYTES})"),
                ));
            }
            Fault::Crash => std::process::exit(CRASHED),
        }
    }
    Ok(())
}

/// Appends `bytes` to the open `file` (at `path`, for errors) and hands them to the operating
/// system. A failed append may leave part of `bytes` at the end of the file, as a crash would:
/// readers of appended files drop a last line without its newline.
pub fn append(file: &mut File, path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_all(file, bytes)
        .and_then(|()| file.flush())
        .with_context(|| format!("cannot append to {}", path.display()))
}

/// Writes `bytes` to `path` so that a reader, or a machine that loses power, sees the old file or
/// the new one, never a part: the bytes go to a temporary file of a name no other writer uses
/// (process id and a counter), which is flushed to disk, renamed onto `path`, and the rename
/// flushed by an fsync of the folder. On an error the temporary file is removed and the old
/// file stays as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = tmp_path(path);
    let written = File::create(&tmp)
        .and_then(|mut f| write_all(&mut f, bytes).and_then(|()| f.sync_all()))
        .with_context(|| format!("cannot write {} (through {})", path.display(), tmp.display()));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()));
    }
    sync_dir(path.parent().unwrap_or(Path::new(".")))
}

/// Flushes a folder's entries (a rename or a new file in it) to disk.
pub fn sync_dir(dir: &Path) -> anyhow::Result<()> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("cannot flush the folder {}", dir.display()))
}

/// A temporary name beside `path` that no other writer, in this process or another, uses.
fn tmp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut name = path.as_os_str().to_owned();
    name.push(format!(
        ".tmp-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    PathBuf::from(name)
}

/// Reads a JSON file into `T`, with the file, the field's path, line and column in the error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
        .map_err(|e| anyhow::anyhow!("{}: {}", field_of(e.path()), e.inner()))
        .with_context(|| format!("{}: invalid config", path.display()))
}

/// A JSON value (a merged config) into `T`, with the field's path in the error:
/// `learner.training.batch_size: invalid type: string "big", expected usize`.
pub fn from_value<T: serde::de::DeserializeOwned>(value: serde_json::Value) -> anyhow::Result<T> {
    serde_path_to_error::deserialize(value).map_err(|e| anyhow::anyhow!("{}: {}", field_of(e.path()), e.inner()))
}

/// A field's path as the config checks write it; the whole config is `(the config)`.
fn field_of(path: &serde_path_to_error::Path) -> String {
    match path.to_string().as_str() {
        "." => "(the config)".to_string(),
        p => p.to_string(),
    }
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    write_atomically(path, serde_json::to_string_pretty(value)?.as_bytes())
}

/// Creates `dir` if needed and checks that files can be written in it.
pub fn ensure_writable_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let probe = tmp_path(&dir.join(".write-test"));
    std::fs::write(&probe, b"ok").with_context(|| format!("cannot write in the output folder {}", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("qe-xtask-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn concurrent_atomic_writers_leave_one_whole_file_and_no_temporary_ones() {
        let dir = temp_dir("atomic");
        let path = dir.join("f.json");
        let contents: Vec<Vec<u8>> = (0..8u8).map(|k| vec![b'a' + k; 64 * 1024]).collect();
        std::thread::scope(|s| {
            for c in &contents {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..20 {
                        write_atomically(path, c).unwrap();
                        let now = std::fs::read(path).unwrap();
                        assert!(contents_of_one_writer(&now), "a reader saw a torn file");
                    }
                });
            }
        });
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        assert_eq!(names, vec!["f.json".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn contents_of_one_writer(bytes: &[u8]) -> bool {
        bytes.len() == 64 * 1024 && bytes.iter().all(|&b| b == bytes[0])
    }

    #[test]
    fn a_failed_write_keeps_the_old_file() {
        let dir = temp_dir("failed");
        let path = dir.join("sub").join("f.json");
        // The folder does not exist: the write fails, naming the file, and leaves nothing behind.
        let e = format!("{:#}", write_atomically(&path, b"new").unwrap_err());
        assert!(e.contains("f.json.tmp-"), "{e}");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        write_atomically(&path, b"old").unwrap();
        // A folder where the file should be: the rename fails and the temporary file goes.
        let blocked = dir.join("sub").join("blocked");
        std::fs::create_dir_all(blocked.join("inside")).unwrap();
        assert!(write_atomically(&blocked, b"x").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        let left: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 2, "f.json and the folder `blocked`, no temporary file");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
