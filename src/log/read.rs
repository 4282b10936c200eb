//! Reading touchdown's MCAP logs back: every message of a topic, parsed.

use std::path::Path;

use super::LogError;

/// One message: log time and parsed JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    /// Log time in nanoseconds.
    pub log_time_ns: u64,
    /// The message.
    pub value: serde_json::Value,
}

/// One message as stored: log time, sequence number and the encoded bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Log time in nanoseconds.
    pub log_time_ns: u64,
    /// Sequence number on its channel.
    pub sequence: u32,
    /// The message bytes.
    pub data: Vec<u8>,
}

/// All messages of the given topics as stored, in file order, keyed by topic.
pub fn read_raw_topics(
    path: &Path,
    topics: &[&str],
) -> Result<std::collections::BTreeMap<String, Vec<RawMessage>>, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let mut out: std::collections::BTreeMap<String, Vec<RawMessage>> =
        topics.iter().map(|t| (t.to_string(), Vec::new())).collect();
    let stream = mcap::MessageStream::new(&bytes).map_err(|cause| LogError::Mcap {
        path: path.to_path_buf(),
        cause,
    })?;
    for message in stream {
        let message = message.map_err(|cause| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        })?;
        let Some(list) = out.get_mut(&message.channel.topic) else {
            continue;
        };
        list.push(RawMessage {
            log_time_ns: message.log_time,
            sequence: message.sequence,
            data: message.data.into_owned(),
        });
    }
    Ok(out)
}

/// All messages of the given topics, in file order, keyed by topic.
pub fn read_topics(
    path: &Path,
    topics: &[&str],
) -> Result<std::collections::BTreeMap<String, Vec<LoggedMessage>>, LogError> {
    read_raw_topics(path, topics)?
        .into_iter()
        .map(|(topic, raw)| {
            let parsed = raw
                .into_iter()
                .map(|m| {
                    let value =
                        serde_json::from_slice(&m.data).map_err(|e| LogError::BadMessage {
                            path: path.to_path_buf(),
                            topic: topic.clone(),
                            sequence: m.sequence,
                            log_time_ns: m.log_time_ns,
                            reason: e.to_string(),
                        })?;
                    Ok(LoggedMessage {
                        log_time_ns: m.log_time_ns,
                        value,
                    })
                })
                .collect::<Result<Vec<_>, LogError>>()?;
            Ok((topic, parsed))
        })
        .collect()
}

/// A metadata record's map, by record name (the first with that name).
pub fn metadata(
    path: &Path,
    name: &str,
) -> Result<Option<std::collections::BTreeMap<String, String>>, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let reader = mcap::read::LinearReader::new(&bytes).map_err(|cause| LogError::Mcap {
        path: path.to_path_buf(),
        cause,
    })?;
    for record in reader {
        if let mcap::records::Record::Metadata(m) = record.map_err(|cause| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        })? && m.name == name
        {
            return Ok(Some(m.metadata));
        }
    }
    Ok(None)
}

/// The resolved machine configuration a run was made with (its `touchdown.run` metadata).
pub fn run_config(path: &Path) -> Result<crate::config::MachineConfig, LogError> {
    let bad = |reason: String| LogError::BadMessage {
        path: path.to_path_buf(),
        topic: "metadata touchdown.run".into(),
        sequence: 0,
        log_time_ns: 0,
        reason,
    };
    let meta = metadata(path, "touchdown.run")?
        .ok_or_else(|| bad("missing: not a touchdown log".into()))?;
    let text = meta
        .get("config_toml")
        .ok_or_else(|| bad("has no config_toml".into()))?;
    crate::config::MachineConfig::from_toml_str(
        text,
        crate::config::Source::File(path.to_path_buf()),
    )
    .map_err(|e| bad(e.to_string()))
}
