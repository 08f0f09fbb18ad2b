//! `--probe VID:PID[:SERIAL]`: which probe to use when several are attached, and the probes
//! probe-rs sees.
use std::{fmt, str::FromStr};

use crate::error::ProbeError;

/// A probe as listed: USB ids, serial number, name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProbeInfo {
    /// USB vendor id.
    pub vid: u16,
    /// USB product id.
    pub pid: u16,
    /// USB serial number, when the probe has one.
    pub serial: Option<String>,
    /// What probe-rs calls it ("CMSIS-DAP", "ST-Link V2", ...).
    pub name: String,
}

impl fmt::Display for ProbeInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04x}:{:04x}", self.vid, self.pid)?;
        if let Some(serial) = &self.serial {
            write!(f, ":{serial}")?;
        }
        write!(f, " {}", self.name)
    }
}

/// `VID:PID[:SERIAL]`, ids in hex.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Selector {
    /// USB vendor id.
    pub vid: u16,
    /// USB product id.
    pub pid: u16,
    /// Serial number to match, when given.
    pub serial: Option<String>,
}

/// A `--probe` that is not `VID:PID[:SERIAL]`.
#[derive(Debug, thiserror::Error)]
#[error("--probe '{text}' is not VID:PID[:SERIAL] with hex ids (e.g. 0d28:0204 or 0d28:0204:0240000032044e45); `rig bench list` shows the attached probes' ids")]
pub struct BadSelector {
    /// What was given.
    pub text: String,
}

impl FromStr for Selector {
    type Err = BadSelector;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = || BadSelector {
            text: text.to_string(),
        };
        let mut parts = text.splitn(3, ':');
        let mut id = || {
            parts
                .next()
                .filter(|p| !p.is_empty() && p.len() <= 4)
                .and_then(|p| u16::from_str_radix(p, 16).ok())
        };
        let (vid, pid) = (id().ok_or_else(bad)?, id().ok_or_else(bad)?);
        let serial = match parts.next() {
            None => None,
            Some("") => return Err(bad()),
            Some(s) => Some(s.to_string()),
        };
        Ok(Self { vid, pid, serial })
    }
}

impl fmt::Display for Selector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04x}:{:04x}", self.vid, self.pid)?;
        if let Some(serial) = &self.serial {
            write!(f, ":{serial}")?;
        }
        Ok(())
    }
}

impl Selector {
    /// Whether `probe` is the one selected.
    pub fn matches(&self, probe: &ProbeInfo) -> bool {
        self.vid == probe.vid
            && self.pid == probe.pid
            && self
                .serial
                .as_ref()
                .is_none_or(|s| probe.serial.as_ref() == Some(s))
    }
}

/// The one probe to use among `probes`: the only one, or the one `selector` names.
pub fn select<'a>(
    probes: &'a [ProbeInfo],
    selector: Option<&Selector>,
) -> Result<&'a ProbeInfo, ProbeError> {
    match (probes, selector) {
        ([], _) => Err(ProbeError::NoProbe),
        (_, Some(selector)) => {
            let mut matching = probes.iter().filter(|p| selector.matches(p));
            match (matching.next(), matching.next()) {
                (Some(one), None) => Ok(one),
                (None, _) => Err(ProbeError::ProbeNotFound {
                    selector: selector.clone(),
                    attached: probes.to_vec(),
                }),
                (Some(_), Some(_)) => Err(ProbeError::SeveralProbes {
                    attached: probes
                        .iter()
                        .filter(|p| selector.matches(p))
                        .cloned()
                        .collect(),
                }),
            }
        }
        ([one], None) => Ok(one),
        (many, None) => Err(ProbeError::SeveralProbes {
            attached: many.to_vec(),
        }),
    }
}
