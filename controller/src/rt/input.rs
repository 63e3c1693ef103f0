//! Checked input for the binaries: files read with a size limit (never `/dev/zero` into
//! memory, never a FIFO that blocks forever) and numeric flags parsed into their ranges
//! (never a panic on `inf`, `1e300` or an overflowing product).

use std::io::Read;
use std::path::Path;

/// Largest URDF or behavior file read (bytes): far above any real one (the shipped
/// humanoid is 20 kB), small enough to read and parse in milliseconds.
pub const MAX_TEXT_FILE: u64 = 4 << 20;

/// Why a text file was not read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read the file: {0}")]
    Io(#[from] std::io::Error),
    #[error("not a regular file (a device, FIFO, socket or directory)")]
    NotAFile,
    #[error("larger than {max} bytes")]
    TooLarge { max: u64 },
    #[error("not UTF-8 text")]
    NotUtf8,
}

/// Read `path` as UTF-8 text of at most `max` bytes. Only regular files are read (checked
/// on the opened file; the open itself never blocks on a FIFO), and at most `max + 1`
/// bytes are ever taken from it.
pub fn read_text_file(path: &Path, max: u64) -> Result<String, ReadError> {
    use std::os::unix::fs::OpenOptionsExt;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(ReadError::NotAFile);
    }
    if meta.len() > max {
        return Err(ReadError::TooLarge { max });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        // It grew while read.
        return Err(ReadError::TooLarge { max });
    }
    String::from_utf8(bytes).map_err(|_| ReadError::NotUtf8)
}

/// A clap value parser for an `f64` that is finite and within `lo..=hi`.
pub fn f64_in(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
    move |s: &str| {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("'{s}' is not a number"))?;
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            // As given: 1e300 printed in full would be 301 digits.
            Err(format!("{} is outside {lo}..={hi}", s.trim()))
        }
    }
}

/// A clap value parser for a `u64` within `lo..=hi`, or exactly 0 when `zero` (an "off"
/// or "take the peer's" value).
pub fn u64_in(
    lo: u64,
    hi: u64,
    zero: bool,
) -> impl Fn(&str) -> Result<u64, String> + Clone + Send + Sync {
    move |s: &str| {
        let x: u64 = s
            .trim()
            .parse()
            .map_err(|_| format!("'{s}' is not a whole number ≥ 0 (at most {hi})"))?;
        if (lo..=hi).contains(&x) || (zero && x == 0) {
            Ok(x)
        } else if zero {
            Err(format!("{x} is neither 0 nor within {lo}..={hi}"))
        } else {
            Err(format!("{x} is outside {lo}..={hi}"))
        }
    }
}

/// [`u64_in`] for `usize`.
pub fn usize_in(
    lo: usize,
    hi: usize,
) -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync {
    let f = u64_in(lo as u64, hi as u64, false);
    move |s: &str| f(s).map(|x| x as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_read_only_when_small_and_regular() {
        let dir = std::env::temp_dir().join(format!("wbc-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let small = dir.join("small.toml");
        std::fs::write(&small, "name = \"x\"\n").unwrap();
        assert_eq!(read_text_file(&small, 100).unwrap(), "name = \"x\"\n");
        assert!(matches!(
            read_text_file(&small, 5),
            Err(ReadError::TooLarge { max: 5 })
        ));
        let binary = dir.join("bin");
        std::fs::write(&binary, [0xff, 0xfe, 0]).unwrap();
        assert!(matches!(
            read_text_file(&binary, 100),
            Err(ReadError::NotUtf8)
        ));
        assert!(matches!(
            read_text_file(Path::new("/dev/zero"), MAX_TEXT_FILE),
            Err(ReadError::NotAFile)
        ));
        assert!(matches!(
            read_text_file(&dir, 100),
            Err(ReadError::NotAFile)
        ));
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(matches!(
            read_text_file(&fifo, 100),
            Err(ReadError::NotAFile)
        ));
        assert!(matches!(
            read_text_file(&dir.join("absent"), 100),
            Err(ReadError::Io(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn numbers_out_of_range_are_errors() {
        let secs = f64_in(0.0, 1e6);
        assert_eq!(secs("2.5"), Ok(2.5));
        for bad in ["inf", "-inf", "nan", "1e300", "-1", "x", ""] {
            assert!(secs(bad).is_err(), "{bad}");
        }
        let period = u64_in(10, 1_000_000, true);
        assert_eq!(period("0"), Ok(0));
        assert_eq!(period("1000"), Ok(1000));
        for bad in [
            "5",
            "1000001",
            "18446744073709551615",
            "18446744073709551616",
            "-1",
        ] {
            assert!(period(bad).is_err(), "{bad}");
        }
        assert!(u64_in(1, 10, false)("0").is_err());
        assert_eq!(usize_in(1, 10)("10"), Ok(10));
    }
}
