//! The decoder's steps after the network, on the 30 fps clip, and how far a decoding goes
//! ([`Decoding`]). The product runs every step; the earlier stops exist to measure what the
//! network alone generates and what each step adds (`giraf eval success --decoding …`).
//! - [`hand_coupling`]: generated part motion gated by the hands (the part moves only while held).
//! - [`hand_reach`]: the hand about to move the part takes hold of its handle (arm IK).
//! - [`body_follow`]: the body steps after a held part that leaves the arm's reach.
//!
//! They sit above `data` (its IK, rig and joint limits) and below `generate`, which runs them.
pub mod body_follow;
pub mod hand_coupling;
pub mod hand_reach;

use serde::{Deserialize, Serialize};

/// The decoder's steps after the network, each including those before it.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, Hash,
)]
#[serde(rename_all = "snake_case")]
pub enum Decoding {
    /// The part's state as the network generated it.
    Network,
    /// The part moves only while a hand holds it ([`hand_coupling`]).
    HandCoupling,
    /// … and the hand about to move the part first takes hold of its handle
    /// ([`hand_reach`]).
    HandReach,
    /// … and the body steps after a held part that leaves the arm's reach
    /// ([`body_follow`]): what the product decodes.
    #[default]
    BodyFollow,
}

impl Decoding {
    pub const ALL: [Decoding; 4] =
        [Decoding::Network, Decoding::HandCoupling, Decoding::HandReach, Decoding::BodyFollow];

    pub fn hand_coupling(self) -> bool {
        self >= Decoding::HandCoupling
    }

    pub fn hand_reach(self) -> bool {
        self >= Decoding::HandReach
    }

    pub fn body_follow(self) -> bool {
        self >= Decoding::BodyFollow
    }

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Decoding::Network => "network",
            Decoding::HandCoupling => "hand-coupling",
            Decoding::HandReach => "hand-reach",
            Decoding::BodyFollow => "body-follow",
        }
    }

    pub fn from_name(name: &str) -> crate::error::Result<Self> {
        Self::ALL.into_iter().find(|d| d.name() == name).ok_or_else(|| {
            crate::error::Error::invalid(format!(
                "unknown decoding {name:?}: expected one of {}",
                Self::ALL.map(Decoding::name).join(", ")
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_step_includes_the_ones_before_and_names_round_trip() {
        let flags = |d: Decoding| (d.hand_coupling(), d.hand_reach(), d.body_follow());
        assert_eq!(flags(Decoding::Network), (false, false, false));
        assert_eq!(flags(Decoding::HandCoupling), (true, false, false));
        assert_eq!(flags(Decoding::HandReach), (true, true, false));
        assert_eq!(flags(Decoding::BodyFollow), (true, true, true));
        assert_eq!(Decoding::default(), Decoding::BodyFollow);
        for d in Decoding::ALL {
            assert_eq!(Decoding::from_name(d.name()).unwrap(), d);
        }
        let e = Decoding::from_name("reach").unwrap_err().to_string();
        assert!(e.contains("\"reach\"") && e.contains("hand-reach"), "{e}");
    }
}
