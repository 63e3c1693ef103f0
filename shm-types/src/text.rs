//! Fixed-size, NUL-padded UTF-8 names on the wire.

use core::fmt;

/// Why a name cannot go on the wire or be read from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NameError {
    /// The name does not fit its field.
    TooLong { name: String, capacity: usize },
    /// The name contains a NUL byte (NUL marks the end on the wire).
    ContainsNul(String),
    /// The field's bytes are not UTF-8.
    NotUtf8,
    /// More joints than [`crate::MAX_DOF`].
    TooManyJoints(usize),
}

impl fmt::Display for NameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NameError::TooLong { name, capacity } => {
                write!(f, "name '{name}' is longer than {capacity} bytes")
            }
            NameError::ContainsNul(name) => write!(f, "name {name:?} contains a NUL byte"),
            NameError::NotUtf8 => write!(f, "name field is not UTF-8"),
            NameError::TooManyJoints(n) => {
                write!(
                    f,
                    "{n} joints, the messages carry at most {}",
                    crate::MAX_DOF
                )
            }
        }
    }
}

impl std::error::Error for NameError {}

/// `name` as a NUL-padded field of `N` bytes.
pub fn encode_name<const N: usize>(name: &str) -> Result<[u8; N], NameError> {
    if name.len() > N {
        return Err(NameError::TooLong {
            name: name.to_string(),
            capacity: N,
        });
    }
    if name.as_bytes().contains(&0) {
        return Err(NameError::ContainsNul(name.to_string()));
    }
    let mut out = [0u8; N];
    out[..name.len()].copy_from_slice(name.as_bytes());
    Ok(out)
}

/// The name in a NUL-padded field (up to the first NUL).
pub fn decode_name(field: &[u8]) -> Result<&str, NameError> {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    core::str::from_utf8(&field[..end]).map_err(|_| NameError::NotUtf8)
}

/// 64-bit FNV-1a over the joint name fields in order (all bytes, padding included).
pub fn joint_names_hash(names: &[[u8; crate::JOINT_NAME_LEN]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in names.iter().flatten() {
        h ^= u64::from(*byte);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
