//! Files opened the way a run's data needs: writes never follow a symbolic link (a link left in a
//! run folder cannot turn a run's append into a write elsewhere), and reads take only a regular
//! file of a size they can hold (a link to `/dev/zero` or a pipe is refused, not read until memory
//! runs out, or waited on).

use std::fs::{File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// The most a text file read whole (a config, a plan, `metrics.csv`, an actions file) may hold.
pub const TEXT_LIMIT: u64 = 1 << 30;

/// An error saying what is wrong with the file itself.
fn refused(why: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, why)
}

/// The flags every write opens with: not through a link, and without waiting on a pipe.
fn no_follow(options: &mut OpenOptions) -> &mut OpenOptions {
    options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
}

/// A write's open, its refusals in words: a symbolic link and what is not a regular file.
fn open_for_writing(path: &Path, options: &mut OpenOptions) -> io::Result<File> {
    let file = no_follow(options).open(path).map_err(|e| match e.raw_os_error() {
        Some(libc::ELOOP) => refused("it is a symbolic link, and a run writes its files only in place".into()),
        Some(libc::ENXIO) => refused("it is a pipe with no reader, not a file".into()),
        _ => e,
    })?;
    regular(&file)?;
    Ok(file)
}

/// Refuse a device, a pipe, a socket or a folder.
fn regular(file: &File) -> io::Result<u64> {
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(refused("it is not a regular file (a device, a pipe or a folder)".into()));
    }
    Ok(meta.len())
}

/// Whether a rename may put a new file where `path` is: nothing there, or a regular file. A
/// rename does not follow a link, it replaces it, and it replaces a device or a pipe as readily.
pub fn replaceable(path: &Path) -> io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_symlink() => {
            Err(refused("it is a symbolic link, which a write would replace rather than write through".into()))
        }
        Ok(meta) if !meta.is_file() => Err(refused("it is not a regular file (a device, a pipe or a folder)".into())),
        Ok(_) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    }
}

/// The folder `path` lies in: `.` for a bare file name.
pub fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Make the folder `path` (and those above it) for a command's outputs; a file there is refused
/// in words, not as the system's "File exists".
pub fn create_folder(path: &Path) -> io::Result<()> {
    if path.exists() && !path.is_dir() {
        return Err(refused("it is a file, not a folder".into()));
    }
    std::fs::create_dir_all(path)
}

/// Create (or empty) `path` for writing.
pub fn create(path: &Path) -> io::Result<File> {
    open_for_writing(path, OpenOptions::new().write(true).create(true).truncate(true))
}

/// Open `path` for appending, creating it when missing.
pub fn append(path: &Path) -> io::Result<File> {
    open_for_writing(path, OpenOptions::new().create(true).append(true))
}

/// Open an existing `path` for reading and writing in place.
pub fn update(path: &Path) -> io::Result<File> {
    open_for_writing(path, OpenOptions::new().read(true).write(true))
}

/// Write `contents` to `path`, not through a link.
pub fn write(path: &Path, contents: &[u8]) -> io::Result<()> {
    use std::io::Write;
    create(path)?.write_all(contents)
}

/// Open a regular file for reading (through a link, which a user may give on purpose); its
/// length in bytes beside it.
pub fn open(path: &Path) -> io::Result<(File, u64)> {
    let file = OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path)?;
    let len = regular(&file)?;
    Ok((file, len))
}

/// The bytes of the regular file `path`, refused past `limit` bytes.
pub fn read(path: impl AsRef<Path>, limit: u64) -> io::Result<Vec<u8>> {
    let (file, len) = open(path.as_ref())?;
    if len > limit {
        return Err(refused(format!("it holds {len} bytes, more than the {limit} it may")));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // A file that grows while read is cut at the limit, never read without end.
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(refused(format!("it grew past the {limit} bytes it may hold while being read")));
    }
    Ok(bytes)
}

/// The text of the regular file `path`, at most [`TEXT_LIMIT`] bytes.
pub fn read_text(path: impl AsRef<Path>) -> io::Result<String> {
    String::from_utf8(read(path, TEXT_LIMIT)?).map_err(|_| refused("it is not UTF-8 text".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_refuse_links_and_reads_refuse_devices_pipes_and_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("elsewhere");
        std::fs::write(&target, "kept\n").unwrap();
        let link = dir.path().join("metrics.csv");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        for err in [append(&link).unwrap_err(), create(&link).unwrap_err(), update(&link).unwrap_err()] {
            assert!(err.to_string().contains("symbolic link"), "{err}");
        }
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "kept\n");
        // A link read on purpose is followed to its regular file.
        assert_eq!(read_text(&link).unwrap(), "kept\n");
        assert!(read(&target, 4).unwrap_err().to_string().contains("more than the 4"));

        let zero = dir.path().join("zero");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        assert!(read_text(&zero).unwrap_err().to_string().contains("not a regular file"));
        let pipe = dir.path().join("pipe");
        let c = std::ffi::CString::new(pipe.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // Neither waits for a writer or a reader.
        assert!(read_text(&pipe).unwrap_err().to_string().contains("not a regular file"));
        assert!(append(&pipe).unwrap_err().to_string().contains("pipe"));
        assert!(read_text(dir.path()).is_err());

        let plain = dir.path().join("log.jsonl");
        write(&plain, b"a").unwrap();
        std::io::Write::write_all(&mut append(&plain).unwrap(), b"b").unwrap();
        assert_eq!(read_text(&plain).unwrap(), "ab");
    }
}
