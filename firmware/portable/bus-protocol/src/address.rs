//! Bus addresses and actuator (servo) addressing.
//!
//! Every node on the RS485 bus has a one-byte address:
//!
//! | address        | node                                                    |
//! |----------------|---------------------------------------------------------|
//! | `0x00`         | IA board (the only node that talks on its own initiative) |
//! | `0x01..=0x0F`  | multi-function (MF) boards, set by their 4 address switches |
//! | `0x10`         | power board (fixed)                                      |
//! | `0xFF`         | broadcast `All_Boards` (destination only)                |
//!
//! Any other value is invalid and rejected with [`AddressError`].
//!
//! Servos are addressed by the IA with a *global* ID: `board address × 10 + local ID`, where the
//! local ID is `0..=5` for PWM hobby servos and `6..=9` for AX-12 Dynamixel servos (the local ID
//! is then also the AX-12's Dynamixel bus ID). Global IDs therefore range over `10..=159`.

use core::fmt;

/// A node address on the bus. Construct with [`Address::new`] (validating) or the constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Address(u8);

/// Why a byte is not a valid [`Address`], servo ID or board number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum AddressError {
    /// The byte is not one of the defined node addresses.
    InvalidAddress(u8),
    /// The byte is a valid address but not a multi-function board (`1..=15`).
    NotAMultiFunctionBoard(u8),
    /// The global servo ID does not name an existing servo (board `1..=15`, local `0..=9`).
    InvalidGlobalServoId(u8),
    /// The local servo ID is out of range for its kind (PWM `0..=5`, AX-12 `6..=9`).
    InvalidLocalServo(u8),
    /// Broadcast is only allowed as a destination.
    BroadcastAsSource,
}

impl fmt::Display for AddressError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            AddressError::InvalidAddress(b) => write!(
                f,
                "invalid bus address 0x{b:02X} (valid: 0x00 IA, 0x01-0x0F MF, 0x10 power, 0xFF broadcast)"
            ),
            AddressError::NotAMultiFunctionBoard(b) => {
                write!(f, "address 0x{b:02X} is not a multi-function board (1..=15)")
            }
            AddressError::InvalidGlobalServoId(b) => write!(
                f,
                "global servo ID {b} does not exist (board 1..=15 x 10 + local 0..=9, i.e. 10..=159)"
            ),
            AddressError::InvalidLocalServo(b) => write!(
                f,
                "local servo ID {b} does not exist (PWM 0..=5, AX-12 6..=9)"
            ),
            AddressError::BroadcastAsSource => f.write_str("broadcast address used as a source"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for AddressError {}

#[cfg(feature = "defmt")]
impl defmt::Format for AddressError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

impl Address {
    /// The IA board.
    pub const IA: Address = Address(0x00);
    /// The power board (fixed address).
    pub const POWER: Address = Address(0x10);
    /// Broadcast to all boards (`All_Boards`); valid as a destination only.
    pub const BROADCAST: Address = Address(0xFF);
    /// Lowest multi-function board address.
    pub const MF_FIRST: u8 = 1;
    /// Highest multi-function board address (4 address switches).
    pub const MF_LAST: u8 = 15;

    /// Validates a raw address byte.
    pub const fn new(raw: u8) -> Result<Address, AddressError> {
        match raw {
            0x00..=0x10 | 0xFF => Ok(Address(raw)),
            _ => Err(AddressError::InvalidAddress(raw)),
        }
    }

    /// The address of multi-function board `n` (`1..=15`).
    pub const fn multi_function(n: u8) -> Result<Address, AddressError> {
        if n >= Self::MF_FIRST && n <= Self::MF_LAST {
            Ok(Address(n))
        } else {
            Err(AddressError::NotAMultiFunctionBoard(n))
        }
    }

    /// The raw byte.
    pub const fn raw(self) -> u8 {
        self.0
    }

    /// What kind of node this address designates.
    pub const fn kind(self) -> NodeKind {
        match self.0 {
            0x00 => NodeKind::Ia,
            0x10 => NodeKind::Power,
            0xFF => NodeKind::Broadcast,
            _ => NodeKind::MultiFunction,
        }
    }

    /// `true` for the broadcast address.
    pub const fn is_broadcast(self) -> bool {
        self.0 == 0xFF
    }

    /// `true` if a frame with destination `self` is addressed to node `me` (directly or by
    /// broadcast).
    pub const fn reaches(self, me: Address) -> bool {
        self.0 == 0xFF || self.0 == me.0
    }
}

impl TryFrom<u8> for Address {
    type Error = AddressError;
    fn try_from(raw: u8) -> Result<Self, Self::Error> {
        Address::new(raw)
    }
}

impl From<Address> for u8 {
    fn from(a: Address) -> u8 {
        a.0
    }
}

impl fmt::Display for Address {
    /// `IA`, `MF3`, `PWR`, `ALL`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind() {
            NodeKind::Ia => f.write_str("IA"),
            NodeKind::Power => f.write_str("PWR"),
            NodeKind::Broadcast => f.write_str("ALL"),
            NodeKind::MultiFunction => write!(f, "MF{}", self.0),
        }
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Address {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// The kind of node an [`Address`] designates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NodeKind {
    /// The IA (decision) board, address 0.
    Ia,
    /// A multi-function board, addresses 1..=15.
    MultiFunction,
    /// The power board, address 0x10.
    Power,
    /// Broadcast, 0xFF.
    Broadcast,
}

/// A set of node kinds, used by the instruction table to say who may send an instruction and to
/// whom it may be addressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Nodes(u8);

impl Nodes {
    /// No node.
    pub const NONE: Nodes = Nodes(0);
    /// The IA board.
    pub const IA: Nodes = Nodes(1);
    /// Any multi-function board.
    pub const MF: Nodes = Nodes(2);
    /// The power board.
    pub const POWER: Nodes = Nodes(4);
    /// The broadcast address.
    pub const BROADCAST: Nodes = Nodes(8);
    /// Every board but the IA (MF and power).
    pub const BOARDS: Nodes = Nodes(2 | 4);

    /// Union.
    pub const fn or(self, other: Nodes) -> Nodes {
        Nodes(self.0 | other.0)
    }

    /// `true` if `kind` belongs to the set.
    pub const fn contains(self, kind: NodeKind) -> bool {
        let bit = match kind {
            NodeKind::Ia => 1,
            NodeKind::MultiFunction => 2,
            NodeKind::Power => 4,
            NodeKind::Broadcast => 8,
        };
        self.0 & bit != 0
    }

    /// `true` if the address's kind belongs to the set.
    pub const fn contains_address(self, a: Address) -> bool {
        self.contains(a.kind())
    }
}

impl core::ops::BitOr for Nodes {
    type Output = Nodes;
    fn bitor(self, rhs: Nodes) -> Nodes {
        self.or(rhs)
    }
}

impl fmt::Display for Nodes {
    /// `IA`, `MF, power`, `broadcast`, ... joined with `, `; `-` for the empty set.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = [
            (Nodes::IA, "IA"),
            (Nodes::MF, "MF"),
            (Nodes::POWER, "power"),
            (Nodes::BROADCAST, "broadcast"),
        ];
        let mut first = true;
        for (n, name) in names {
            if self.0 & n.0 != 0 {
                if !first {
                    f.write_str(", ")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        if first {
            f.write_str("-")?;
        }
        Ok(())
    }
}

/// A servo as seen by the multi-function board that drives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LocalServo {
    /// PWM hobby servo output `0..=5`.
    Pwm(u8),
    /// AX-12 with Dynamixel bus ID `6..=9` (equal to its local ID).
    Ax12(u8),
}

impl LocalServo {
    /// Classifies a local ID `0..=9`.
    pub const fn from_local_id(local: u8) -> Result<LocalServo, AddressError> {
        match local {
            0..=5 => Ok(LocalServo::Pwm(local)),
            6..=9 => Ok(LocalServo::Ax12(local)),
            _ => Err(AddressError::InvalidLocalServo(local)),
        }
    }

    /// The local ID `0..=9` (for AX-12, also the Dynamixel bus ID).
    pub const fn local_id(self) -> u8 {
        match self {
            LocalServo::Pwm(n) | LocalServo::Ax12(n) => n,
        }
    }

    /// Checks the ID is in range for its kind.
    pub const fn validate(self) -> Result<LocalServo, AddressError> {
        match self {
            LocalServo::Pwm(n) if n <= 5 => Ok(self),
            LocalServo::Ax12(n) if n >= 6 && n <= 9 => Ok(self),
            _ => Err(AddressError::InvalidLocalServo(self.local_id())),
        }
    }
}

/// A servo as addressed by the IA: `board × 10 + local ID`, `10..=159`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GlobalServoId(pub(crate) u8);

impl GlobalServoId {
    /// Smallest valid global ID (board 1, local 0).
    pub const MIN: u8 = 10;
    /// Largest valid global ID (board 15, local 9).
    pub const MAX: u8 = 159;

    /// Validates a raw global ID.
    pub const fn new(raw: u8) -> Result<GlobalServoId, AddressError> {
        if raw >= Self::MIN && raw <= Self::MAX {
            Ok(GlobalServoId(raw))
        } else {
            Err(AddressError::InvalidGlobalServoId(raw))
        }
    }

    /// Builds the global ID of `servo` on multi-function board `board`.
    pub const fn from_parts(
        board: Address,
        servo: LocalServo,
    ) -> Result<GlobalServoId, AddressError> {
        if !matches!(board.kind(), NodeKind::MultiFunction) {
            return Err(AddressError::NotAMultiFunctionBoard(board.raw()));
        }
        match servo.validate() {
            Ok(s) => Ok(GlobalServoId(board.raw() * 10 + s.local_id())),
            Err(e) => Err(e),
        }
    }

    /// The raw byte.
    pub const fn raw(self) -> u8 {
        self.0
    }

    /// The multi-function board driving this servo (`id / 10`).
    pub const fn board(self) -> Address {
        Address(self.0 / 10)
    }

    /// The servo as seen by its board (`id % 10`).
    pub const fn local(self) -> LocalServo {
        let l = self.0 % 10;
        if l <= 5 {
            LocalServo::Pwm(l)
        } else {
            LocalServo::Ax12(l)
        }
    }

    /// Splits into `(board, local servo)`.
    pub const fn split(self) -> (Address, LocalServo) {
        (self.board(), self.local())
    }
}

impl TryFrom<u8> for GlobalServoId {
    type Error = AddressError;
    fn try_from(raw: u8) -> Result<Self, Self::Error> {
        GlobalServoId::new(raw)
    }
}

impl fmt::Display for GlobalServoId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for GlobalServoId {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{=u8}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses() {
        assert_eq!(Address::new(0).unwrap(), Address::IA);
        assert_eq!(Address::new(0x10).unwrap(), Address::POWER);
        assert_eq!(Address::new(0xFF).unwrap(), Address::BROADCAST);
        for raw in 0x11..=0xFE {
            assert_eq!(Address::new(raw), Err(AddressError::InvalidAddress(raw)));
        }
        assert!(Address::multi_function(0).is_err());
        assert!(Address::multi_function(16).is_err());
        assert_eq!(
            Address::multi_function(3).unwrap().kind(),
            NodeKind::MultiFunction
        );
        assert!(Address::BROADCAST.reaches(Address::POWER));
        assert!(!Address::IA.reaches(Address::POWER));
    }

    #[test]
    fn seed_servo_ids() {
        let s12 = GlobalServoId::new(12).unwrap();
        assert_eq!(
            s12.split(),
            (Address::multi_function(1).unwrap(), LocalServo::Pwm(2))
        );
        let s17 = GlobalServoId::new(17).unwrap();
        assert_eq!(s17.local(), LocalServo::Ax12(7));
        let s38 = GlobalServoId::new(38).unwrap();
        assert_eq!(
            s38.split(),
            (Address::multi_function(3).unwrap(), LocalServo::Ax12(8))
        );
    }

    #[test]
    fn servo_round_trip_and_rejects() {
        for raw in 0..=255u8 {
            match GlobalServoId::new(raw) {
                Ok(id) => {
                    let (b, l) = id.split();
                    assert_eq!(GlobalServoId::from_parts(b, l).unwrap(), id);
                }
                Err(e) => assert_eq!(e, AddressError::InvalidGlobalServoId(raw)),
            }
        }
        assert!(GlobalServoId::from_parts(Address::IA, LocalServo::Pwm(1)).is_err());
        assert!(GlobalServoId::from_parts(Address::POWER, LocalServo::Pwm(1)).is_err());
        let b1 = Address::multi_function(1).unwrap();
        assert_eq!(
            GlobalServoId::from_parts(b1, LocalServo::Pwm(6)),
            Err(AddressError::InvalidLocalServo(6))
        );
        assert_eq!(
            GlobalServoId::from_parts(b1, LocalServo::Ax12(5)),
            Err(AddressError::InvalidLocalServo(5))
        );
        assert_eq!(
            LocalServo::from_local_id(10),
            Err(AddressError::InvalidLocalServo(10))
        );
    }
}
