//! Checkpoint files: a small fixed header and a serde payload (bincode 2.0.1,
//! kept behind this one module so the format can be swapped).
//!
//! ```text
//! magic        8 bytes  b"IMARL\0CK"
//! version      u32 LE   FORMAT_VERSION
//! kind         u32 LE length + UTF-8 bytes ("intent-theta", ...)
//! layout       u32 LE   payload layout id (θ: THETA_LAYOUT_ID)
//! payload_len  u64 LE
//! checksum     u64 LE   FNV-1a 64 of the payload
//! payload      payload_len bytes, bincode (standard config) of the value
//! ```
//!
//! Files are written atomically: a temporary file in the same directory,
//! fsync, rename (then the directory is fsynced, best effort).
//!
//! ```no_run
//! use imarl_agent::{checkpoint, Policy};
//! let path = std::path::Path::new("runs/theta.ckpt");
//! checkpoint::save_policy(path, &Policy::default()).unwrap();
//! let policy = checkpoint::load_policy(path).unwrap();
//! ```

use crate::policy::{Policy, THETA_LAYOUT_ID};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The first 8 bytes of every checkpoint.
pub const MAGIC: [u8; 8] = *b"IMARL\0CK";
/// The header format version written (and the only one read).
pub const FORMAT_VERSION: u32 = 1;
/// The payload kind of θ checkpoints.
pub const THETA_KIND: &str = "intent-theta";
/// The payload kind of the anticipating agent's θ: the same shape as the
/// paper's, other meanings ([`crate::anticipation::features`]), so neither
/// policy can be handed the other's.
pub const ANTICIPATE_THETA_KIND: &str = "anticipate-theta";

/// The checkpoint kind of the θ a policy learns (`intent-theta` for every
/// policy but `anticipate`).
pub fn theta_kind(policy: crate::PolicyKind) -> &'static str {
    match policy {
        crate::PolicyKind::Anticipate => ANTICIPATE_THETA_KIND,
        _ => THETA_KIND,
    }
}

/// FNV-1a, 64 bits: the payload checksum (and the layout hash), the world's
/// own hash (scene fingerprints).
pub use imarl_sim::fnv1a64;

/// Why a checkpoint could not be written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointSaveError {
    /// Creating, writing, syncing or renaming the file failed.
    #[error("cannot write checkpoint {path}")]
    Io {
        /// The checkpoint path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The value could not be serialised.
    #[error("cannot encode checkpoint {path}")]
    Encode {
        /// The checkpoint path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: bincode::error::EncodeError,
    },
}

/// Why a checkpoint was refused.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointLoadError {
    /// The file could not be read (e.g. it does not exist).
    #[error("cannot read checkpoint {path}")]
    Io {
        /// The checkpoint path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file ends before its header or its payload does.
    #[error("checkpoint {path} is truncated")]
    Truncated {
        /// The checkpoint path.
        path: PathBuf,
    },
    /// The file does not start with [`MAGIC`]: not a checkpoint.
    #[error("{path} is not an imarl checkpoint (bad magic)")]
    BadMagic {
        /// The checkpoint path.
        path: PathBuf,
    },
    /// The header version is not [`FORMAT_VERSION`].
    #[error(
        "checkpoint {path} has unsupported format version {found} (this build reads {supported})"
    )]
    UnsupportedVersion {
        /// The checkpoint path.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// The payload is of another kind (e.g. an RNN checkpoint given for θ).
    #[error("checkpoint {path} holds {found:?}, expected {expected:?}")]
    WrongKind {
        /// The checkpoint path.
        path: PathBuf,
        /// The kind in the file.
        found: String,
        /// The kind asked for.
        expected: String,
    },
    /// The payload has another layout (e.g. θ of another shape or meaning).
    #[error("checkpoint {path} has layout {found:#010x}, expected {expected:#010x}")]
    WrongLayout {
        /// The checkpoint path.
        path: PathBuf,
        /// The layout id in the file.
        found: u32,
        /// The layout id asked for.
        expected: u32,
    },
    /// The payload's checksum does not match: the file is corrupt.
    #[error("checkpoint {path} is corrupt (checksum mismatch)")]
    ChecksumMismatch {
        /// The checkpoint path.
        path: PathBuf,
    },
    /// The payload passed the checksum but does not decode as the value.
    #[error("cannot decode checkpoint {path}")]
    Decode {
        /// The checkpoint path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: bincode::error::DecodeError,
    },
    /// θ or r̄ holds a NaN or an infinity: no learning step makes one, and
    /// every decision made from it would be meaningless.
    #[error("checkpoint {path} holds a non-finite {what}")]
    NonFinite {
        /// The checkpoint path.
        path: PathBuf,
        /// Which value (`theta[i]`, `average_reward`).
        what: String,
    },
}

/// Writes `value` to `path` as a checkpoint of `kind` and `layout`, atomically.
pub fn save<T: Serialize>(
    path: &Path,
    kind: &str,
    layout: u32,
    value: &T,
) -> Result<(), CheckpointSaveError> {
    let payload =
        bincode::serde::encode_to_vec(value, bincode::config::standard()).map_err(|source| {
            CheckpointSaveError::Encode {
                path: path.to_owned(),
                source,
            }
        })?;
    let mut bytes = Vec::with_capacity(40 + kind.len() + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(kind.len() as u32).to_le_bytes());
    bytes.extend_from_slice(kind.as_bytes());
    bytes.extend_from_slice(&layout.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    write_atomic(path, &bytes, Durability::Fsync).map_err(|source| CheckpointSaveError::Io {
        path: path.to_owned(),
        source,
    })
}

/// What an atomic write must survive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// A crash of the writer: readers see the old file or the new one,
    /// never half of one (temp file, then rename).
    Rename,
    /// Also a power loss: the data and the rename reach the disk before the
    /// call returns (fsync of file and directory, about 10 ms here; what a
    /// learned θ is worth, not a snapshot rewritten every few thousand ticks).
    Fsync,
}

/// Writes `bytes` to `path` atomically: a temp file in the same directory,
/// then rename, with the [`Durability`] asked for.
pub fn write_atomic(path: &Path, bytes: &[u8], durability: Durability) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        if durability == Durability::Fsync {
            file.sync_all()?;
        }
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result?;
    if durability == Durability::Fsync {
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Reads a checkpoint of `kind` and `layout` from `path`.
pub fn load<T: DeserializeOwned>(
    path: &Path,
    kind: &str,
    layout: u32,
) -> Result<T, CheckpointLoadError> {
    let p = || path.to_owned();
    let bytes =
        std::fs::read(path).map_err(|source| CheckpointLoadError::Io { path: p(), source })?;
    let mut r = Reader {
        bytes: &bytes,
        at: 0,
    };
    let truncated = || CheckpointLoadError::Truncated { path: p() };
    let magic = r.take(8).ok_or_else(|| {
        if MAGIC.starts_with(&bytes) {
            truncated()
        } else {
            CheckpointLoadError::BadMagic { path: p() }
        }
    })?;
    if magic != MAGIC {
        return Err(CheckpointLoadError::BadMagic { path: p() });
    }
    let version = r.u32().ok_or_else(truncated)?;
    if version != FORMAT_VERSION {
        return Err(CheckpointLoadError::UnsupportedVersion {
            path: p(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let kind_len = r.u32().ok_or_else(truncated)? as usize;
    let found_kind = r.take(kind_len).ok_or_else(truncated)?;
    if found_kind != kind.as_bytes() {
        return Err(CheckpointLoadError::WrongKind {
            path: p(),
            found: String::from_utf8_lossy(found_kind).into_owned(),
            expected: kind.to_owned(),
        });
    }
    let found_layout = r.u32().ok_or_else(truncated)?;
    if found_layout != layout {
        return Err(CheckpointLoadError::WrongLayout {
            path: p(),
            found: found_layout,
            expected: layout,
        });
    }
    let len = r.u64().ok_or_else(truncated)?;
    let checksum = r.u64().ok_or_else(truncated)?;
    let payload = usize::try_from(len)
        .ok()
        .and_then(|n| r.take(n))
        .ok_or_else(truncated)?;
    if r.at != bytes.len() || fnv1a64(payload) != checksum {
        return Err(CheckpointLoadError::ChecksumMismatch { path: p() });
    }
    let (value, used) = bincode::serde::decode_from_slice(payload, bincode::config::standard())
        .map_err(|source| CheckpointLoadError::Decode { path: p(), source })?;
    if used != payload.len() {
        return Err(CheckpointLoadError::Decode {
            path: p(),
            source: bincode::error::DecodeError::Other("trailing bytes after the payload"),
        });
    }
    Ok(value)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let s = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
}

/// Writes the team's policy (θ, r̄, counters) as an `intent-theta` checkpoint.
pub fn save_policy(path: &Path, policy: &Policy) -> Result<(), CheckpointSaveError> {
    save_policy_of(path, crate::PolicyKind::Intent, policy)
}

/// Writes the team's policy as the checkpoint of `kind`'s θ ([`theta_kind`]).
pub fn save_policy_of(
    path: &Path,
    kind: crate::PolicyKind,
    policy: &Policy,
) -> Result<(), CheckpointSaveError> {
    save(path, theta_kind(kind), THETA_LAYOUT_ID, policy)
}

/// Reads an `intent-theta` checkpoint; refuses another kind or θ layout,
/// and a θ or r̄ that is not finite.
pub fn load_policy(path: &Path) -> Result<Policy, CheckpointLoadError> {
    load_policy_of(path, crate::PolicyKind::Intent)
}

/// [`load_policy`] for `kind`'s θ ([`theta_kind`]): an `anticipate` agent
/// refuses the paper's θ and the other way round.
pub fn load_policy_of(path: &Path, kind: crate::PolicyKind) -> Result<Policy, CheckpointLoadError> {
    let policy: Policy = load(path, theta_kind(kind), THETA_LAYOUT_ID)?;
    let bad = |what: String| CheckpointLoadError::NonFinite {
        path: path.to_owned(),
        what,
    };
    if let Some(i) = policy.theta.0.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("theta[{i}]")));
    }
    if !policy.average_reward.is_finite() {
        return Err(bad("average_reward".into()));
    }
    Ok(policy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::Theta;
    use imarl_sim::RobotId;

    fn dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("imarl-agent-ckpt-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn sample() -> Policy {
        let mut theta = Theta::zeros();
        for (i, t) in theta.0.iter_mut().enumerate() {
            *t = i as f32 * 0.5 - 7.0;
        }
        Policy {
            theta,
            average_reward: -0.125,
            updates_applied: 42,
            last_applied: Some((99, RobotId(2))),
        }
    }

    fn saved(name: &str) -> (PathBuf, Vec<u8>) {
        let path = dir(name).join("theta.ckpt");
        save_policy(&path, &sample()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        (path, bytes)
    }

    #[test]
    fn policy_round_trips_bit_identically() {
        let (path, _) = saved("round-trip");
        assert_eq!(load_policy(&path).unwrap(), sample());
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "no temporary file is left behind");
    }

    #[test]
    fn a_truncated_file_is_refused() {
        let (path, bytes) = saved("truncated");
        for cut in [3, 20, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let err = load_policy(&path).unwrap_err();
            assert!(
                matches!(err, CheckpointLoadError::Truncated { .. }),
                "cut {cut}: {err}"
            );
        }
    }

    #[test]
    fn a_corrupt_byte_fails_the_checksum() {
        let (path, mut bytes) = saved("corrupt");
        let last = bytes.len() - 5;
        bytes[last] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let err = load_policy(&path).unwrap_err();
        assert!(
            matches!(err, CheckpointLoadError::ChecksumMismatch { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("theta.ckpt") && err.to_string().contains("corrupt"));
    }

    #[test]
    fn wrong_magic_version_kind_and_layout_are_refused() {
        let (path, bytes) = saved("header");
        let mut b = bytes.clone();
        b[0] = b'X';
        std::fs::write(&path, &b).unwrap();
        assert!(matches!(
            load_policy(&path),
            Err(CheckpointLoadError::BadMagic { .. })
        ));

        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&7u32.to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        let err = load_policy(&path).unwrap_err();
        assert!(
            matches!(
                err,
                CheckpointLoadError::UnsupportedVersion { found: 7, .. }
            ),
            "{err}"
        );

        std::fs::write(&path, &bytes).unwrap();
        let err = load::<Policy>(&path, "rnn-weights", THETA_LAYOUT_ID).unwrap_err();
        assert!(
            matches!(err, CheckpointLoadError::WrongKind { .. }),
            "{err}"
        );
        let err = load::<Policy>(&path, THETA_KIND, THETA_LAYOUT_ID ^ 1).unwrap_err();
        assert!(
            matches!(err, CheckpointLoadError::WrongLayout { .. }),
            "{err}"
        );
    }

    #[test]
    fn a_theta_with_a_nan_or_an_infinity_is_refused_naming_the_entry() {
        let path = dir("non-finite").join("theta.ckpt");
        let mut policy = sample();
        policy.theta.0[17] = f32::NAN;
        save_policy(&path, &policy).unwrap();
        let err = load_policy(&path).unwrap_err();
        assert!(
            matches!(&err, CheckpointLoadError::NonFinite { what, .. } if what == "theta[17]"),
            "{err}"
        );
        let mut policy = sample();
        policy.average_reward = f32::NEG_INFINITY;
        save_policy(&path, &policy).unwrap();
        let err = load_policy(&path).unwrap_err();
        assert!(err.to_string().contains("average_reward"), "{err}");
    }

    #[test]
    fn a_missing_file_is_an_io_error_naming_the_path() {
        let path = dir("missing").join("nope.ckpt");
        let err = load_policy(&path).unwrap_err();
        assert!(matches!(err, CheckpointLoadError::Io { .. }));
        assert!(err.to_string().contains("nope.ckpt"));
    }

    #[test]
    fn the_generic_layer_stores_any_serde_value() {
        let path = dir("generic").join("v.ckpt");
        let value = (vec![1.5f32, -2.0], String::from("lstm"));
        save(&path, "rnn-weights", 3, &value).unwrap();
        assert_eq!(
            load::<(Vec<f32>, String)>(&path, "rnn-weights", 3).unwrap(),
            value
        );
        let a_file_of_text = path.with_extension("txt");
        std::fs::write(&a_file_of_text, "hello").unwrap();
        assert!(matches!(
            load_policy(&a_file_of_text),
            Err(CheckpointLoadError::BadMagic { .. })
        ));
    }
}
