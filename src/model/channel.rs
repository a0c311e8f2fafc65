//! Polarization channels and the two channel-scale conventions of MODEL.md.

use std::fmt;
use std::str::FromStr;

/// A polarization channel of a measurement: first letter incident state, second detected state.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// s-polarized incident, s-polarized detected.
    Ss,
    /// s-polarized incident, p-polarized detected.
    Sp,
    /// p-polarized incident, s-polarized detected.
    Ps,
    /// p-polarized incident, p-polarized detected.
    Pp,
    /// Unpolarized source, polarization-insensitive detector: the four channels combined
    /// (MODEL.md).
    Unpolarized,
}

impl Channel {
    /// Every channel, in `code` order.
    pub const ALL: [Channel; 5] = [
        Channel::Ss,
        Channel::Sp,
        Channel::Ps,
        Channel::Pp,
        Channel::Unpolarized,
    ];

    /// The name used in data files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Ss => "ss",
            Channel::Sp => "sp",
            Channel::Ps => "ps",
            Channel::Pp => "pp",
            Channel::Unpolarized => "unpolarized",
        }
    }

    /// Index used by the shaders (`CHANNEL` override and per-point channel codes).
    /// Keep in sync with `shaders/shared/model.wgsl`.
    pub fn code(self) -> u32 {
        match self {
            Channel::Ss => 0,
            Channel::Sp => 1,
            Channel::Ps => 2,
            Channel::Pp => 3,
            Channel::Unpolarized => 4,
        }
    }

    /// Whether this is one of the four polarized channels (not `Unpolarized`).
    pub fn is_polarized(self) -> bool {
        self != Channel::Unpolarized
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error for an unknown channel name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown polarization '{0}' (expected ss, sp, ps, pp or unpolarized)")]
pub struct UnknownChannel(pub String);

impl FromStr for Channel {
    type Err = UnknownChannel;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "ss" => Ok(Channel::Ss),
            "sp" => Ok(Channel::Sp),
            "ps" => Ok(Channel::Ps),
            "pp" => Ok(Channel::Pp),
            "unpolarized" | "unp" => Ok(Channel::Unpolarized),
            other => Err(UnknownChannel(other.to_string())),
        }
    }
}

/// How a channel's model is scaled (MODEL.md, "Channel scale").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Convention {
    /// Thesis Eq. 27 as written: Q_ab/2 and rho_d/pi for every channel (Q_unp = sum of four).
    #[default]
    Thesis,
    /// Polarized channels use Q_ab and rho_d/(2 pi); unpolarized uses (sum)/2 and rho_d/pi.
    Mueller,
}

impl Convention {
    /// The name on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Convention::Thesis => "thesis",
            Convention::Mueller => "mueller",
        }
    }

    /// Index used by the shaders; keep in sync with `shaders/shared/model.wgsl`.
    pub fn code(self) -> u32 {
        match self {
            Convention::Thesis => 0,
            Convention::Mueller => 1,
        }
    }
}

impl fmt::Display for Convention {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Convention {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "thesis" => Ok(Convention::Thesis),
            "mueller" => Ok(Convention::Mueller),
            other => Err(format!(
                "unknown convention '{other}' (expected thesis or mueller)"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention_names_read_back() {
        for c in [Convention::Thesis, Convention::Mueller] {
            assert_eq!(c.to_string().parse::<Convention>(), Ok(c));
            assert_eq!(c.name().parse::<Convention>(), Ok(c));
        }
        assert!("scatmech".parse::<Convention>().is_err());
    }
}
