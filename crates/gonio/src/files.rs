//! Reading and writing files safely, one helper for every reader and writer.
//!
//! Readers open only regular files: a FIFO would block the reader for ever,
//! and `/dev/zero` (directly or through a symlink) would be read until
//! memory runs out; the size read is bounded by the caller's limit even if
//! the file grows while it is read. Writers write a temporary file in the
//! target's folder, unique per call (process id, thread, time and a random
//! key; created exclusively), and rename it into place, so concurrent
//! writers of one path never share a temporary file, the target always holds
//! one complete version, and a failed write leaves nothing behind.

use std::hash::{BuildHasher, Hasher};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Largest file a reader loads whole unless its format says less (4 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 32;

/// What kind of non-regular file `m` is, for the error.
fn kind(m: &std::fs::Metadata) -> &'static str {
    let t = m.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Open `path` for reading if it is a regular file (symlinks followed); its length.
/// The error is the reason, without the file name (callers add it).
pub fn open(path: &Path) -> Result<(std::fs::File, u64), String> {
    // Checked before opening: opening a FIFO blocks until a writer appears.
    let m = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !m.is_file() {
        return Err(format!("{} is not a regular file; only regular files are read", kind(&m)));
    }
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    // Checked again on the open file, in case the path was swapped in between.
    let m = f.metadata().map_err(|e| e.to_string())?;
    if !m.is_file() {
        return Err(format!("{} is not a regular file; only regular files are read", kind(&m)));
    }
    Ok((f, m.len()))
}

/// The bytes of the regular file `path`, at most `limit` of them (more is an error).
pub fn read(path: &Path, limit: u64) -> Result<Vec<u8>, String> {
    let (f, len) = open(path)?;
    if len > limit {
        return Err(format!("{len} bytes is more than the limit of {limit} bytes for this kind of file"));
    }
    let mut out = Vec::new();
    out.try_reserve_exact(len as usize).map_err(|_| format!("cannot allocate {len} bytes to read it"))?;
    // `take`: a file that grows while it is read is cut at the limit, then refused.
    f.take(limit + 1).read_to_end(&mut out).map_err(|e| e.to_string())?;
    if out.len() as u64 > limit {
        return Err(format!("it grew beyond the limit of {limit} bytes while it was read"));
    }
    Ok(out)
}

/// The text of the regular file `path` (UTF-8), at most `limit` bytes.
pub fn read_to_string(path: &Path, limit: u64) -> Result<String, String> {
    String::from_utf8(read(path, limit)?).map_err(|e| format!("byte {} is not UTF-8 text", e.utf8_error().valid_up_to()))
}

/// A temporary name beside `path` that no other call uses: `.{name}.{pid}.{key}.tmp`,
/// the key hashing the thread, the time and a per-call random seed.
fn temp_name(path: &Path, attempt: u32) -> Result<PathBuf, String> {
    let name = path.file_name().ok_or("not a file name")?.to_string_lossy();
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write(format!("{:?}", std::thread::current().id()).as_bytes());
    h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0));
    h.write_u32(attempt);
    Ok(path.with_file_name(format!(".{name}.{}.{:016x}.tmp", std::process::id(), h.finish())))
}

/// Write `path` through a fresh temporary file beside it: `write` fills the
/// temporary file (given by path), which is then synced and renamed over
/// `path`. On any failure the temporary file is removed and `path` is left
/// as it was. The error is the reason, without the file name.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), String> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(format!("the folder {} does not exist", dir.display()));
    }
    // Created exclusively, so that no two calls (of any process) share one.
    let mut attempt = 0;
    let tmp = loop {
        let tmp = temp_name(path, attempt)?;
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(_) => break tmp,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 16 => attempt += 1,
            Err(e) => return Err(format!("cannot create a temporary file in {}: {e}", dir.display())),
        }
    };
    let res = write(&tmp).and_then(|()| {
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(|e| format!("cannot sync: {e}"))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("cannot move the file into place: {e}"))
    });
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Write `bytes` to `path` atomically (see [`write_atomic`]).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_atomic(path, |tmp| std::fs::File::create(tmp).and_then(|mut f| f.write_all(bytes)).map_err(|e| e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gonio-files-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[cfg(unix)]
    #[test]
    fn only_regular_files_are_read() {
        let d = dir("regular");
        // A FIFO: opening it would block until a writer came; it must be refused at once.
        let fifo = d.join("pipe.binary");
        let ok = std::process::Command::new("mkfifo").arg(&fifo).status().map(|s| s.success()).unwrap_or(false);
        assert!(ok, "mkfifo");
        let e = read(&fifo, 1 << 20).unwrap_err();
        assert!(e.contains("FIFO"), "{e}");
        // /dev/zero behind a symlink: refused, not read until memory runs out.
        let zero = d.join("zero.gbtf");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        let e = read(&zero, MAX_FILE_BYTES).unwrap_err();
        assert!(e.contains("character device"), "{e}");
        assert!(read(&d, 10).unwrap_err().contains("directory"));
        // A regular file through a symlink is fine; beyond the limit it is refused.
        let f = d.join("a.txt");
        std::fs::write(&f, b"hello").unwrap();
        std::os::unix::fs::symlink(&f, d.join("b.txt")).unwrap();
        assert_eq!(read(&d.join("b.txt"), 5).unwrap(), b"hello");
        assert!(read(&f, 4).unwrap_err().contains("limit of 4 bytes"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn concurrent_writers_of_one_path_never_mix() {
        let d = dir("atomic");
        let target = d.join("out.bin");
        // Different lengths and contents per writer: a mixed or torn file matches none.
        let inputs: Vec<Vec<u8>> = (0..4u8).map(|k| vec![k + 1; 200_000 + 37 * k as usize]).collect();
        for round in 0..15 {
            std::thread::scope(|s| {
                let hs: Vec<_> = inputs.iter().map(|b| s.spawn(|| write_bytes(&target, b))).collect();
                for h in hs {
                    h.join().unwrap().unwrap_or_else(|e| panic!("round {round}: a write failed: {e}"));
                }
            });
            let got = std::fs::read(&target).unwrap();
            assert!(inputs.contains(&got), "round {round}: the file ({} bytes) equals none of the inputs", got.len());
        }
        // No temporary file is left behind.
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        // A failing writer leaves the old file and no temporary file.
        assert!(write_atomic(&target, |_| Err("boom".into())).is_err());
        assert!(inputs.contains(&std::fs::read(&target).unwrap()));
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
