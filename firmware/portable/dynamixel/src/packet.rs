//! Packets, their encoders and the streaming decoders.

use core::fmt;

use heapless::Vec;
use stream_core::{Framing, FramingError, StreamDecoder, Sync};

/// Packet header bytes.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// Broadcast ID: every servo executes, none answers.
pub const BROADCAST_ID: u8 = 0xFE;
/// Highest unicast ID.
pub const MAX_ID: u8 = 0xFD;
/// Maximum number of parameter bytes this implementation handles (the AX-12's control table
/// is 50 bytes; a SYNC_WRITE to 4 servos of goal position + speed needs 22).
pub const MAX_PARAMS: usize = 128;
/// Maximum packet size: header (2) + ID + LEN + instruction/error + params + checksum.
pub const MAX_PACKET: usize = 6 + MAX_PARAMS;
/// Maximum data bytes of a WRITE / REG_WRITE (the first parameter is the address).
pub const MAX_WRITE_DATA: usize = MAX_PARAMS - 1;
/// Maximum data bytes of a SYNC_WRITE (the first two parameters are address and length).
pub const MAX_SYNC_DATA: usize = MAX_PARAMS - 2;

/// The protocol 1.0 checksum: `!(id + len + code + Σ params) & 0xFF`.
pub fn checksum(id: u8, len: u8, code: u8, params: &[u8]) -> u8 {
    let mut sum = id.wrapping_add(len).wrapping_add(code);
    for &p in params {
        sum = sum.wrapping_add(p);
    }
    !sum
}

/// Instruction codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
#[non_exhaustive]
pub enum InstructionCode {
    /// Does nothing but answer a status packet.
    Ping = 0x01,
    /// Reads `length` bytes from `address`.
    Read = 0x02,
    /// Writes bytes from `address`.
    Write = 0x03,
    /// Writes bytes on hold, executed by ACTION.
    RegWrite = 0x04,
    /// Executes the registered REG_WRITE.
    Action = 0x05,
    /// Restores the factory control table.
    Reset = 0x06,
    /// Writes to several servos at once (broadcast).
    SyncWrite = 0x83,
}

impl InstructionCode {
    /// Every instruction.
    pub const ALL: &'static [InstructionCode] = &[
        InstructionCode::Ping,
        InstructionCode::Read,
        InstructionCode::Write,
        InstructionCode::RegWrite,
        InstructionCode::Action,
        InstructionCode::Reset,
        InstructionCode::SyncWrite,
    ];

    /// Decodes a code.
    pub const fn from_code(c: u8) -> Option<InstructionCode> {
        Some(match c {
            0x01 => InstructionCode::Ping,
            0x02 => InstructionCode::Read,
            0x03 => InstructionCode::Write,
            0x04 => InstructionCode::RegWrite,
            0x05 => InstructionCode::Action,
            0x06 => InstructionCode::Reset,
            0x83 => InstructionCode::SyncWrite,
            _ => return None,
        })
    }

    /// Name as in the Dynamixel manual.
    pub const fn name(self) -> &'static str {
        match self {
            InstructionCode::Ping => "PING",
            InstructionCode::Read => "READ",
            InstructionCode::Write => "WRITE",
            InstructionCode::RegWrite => "REG_WRITE",
            InstructionCode::Action => "ACTION",
            InstructionCode::Reset => "RESET",
            InstructionCode::SyncWrite => "SYNC_WRITE",
        }
    }
}

impl fmt::Display for InstructionCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An instruction with its parameters.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Command {
    /// PING.
    Ping,
    /// READ `length` bytes from `address`.
    Read {
        /// Start address in the control table.
        address: u8,
        /// Number of bytes.
        length: u8,
    },
    /// WRITE `data` from `address`.
    Write {
        /// Start address.
        address: u8,
        /// Bytes (at least one).
        data: Vec<u8, MAX_WRITE_DATA>,
    },
    /// REG_WRITE: like WRITE, executed at the next ACTION.
    RegWrite {
        /// Start address.
        address: u8,
        /// Bytes (at least one).
        data: Vec<u8, MAX_WRITE_DATA>,
    },
    /// ACTION.
    Action,
    /// RESET.
    Reset,
    /// SYNC_WRITE: `data` is N blocks of `[id, d1..dL]` with L = `length`.
    SyncWrite {
        /// Start address.
        address: u8,
        /// Bytes per servo (L ≥ 1).
        length: u8,
        /// N × (1 + L) bytes.
        data: Vec<u8, MAX_SYNC_DATA>,
    },
}

impl Command {
    /// Its instruction code.
    pub fn code(&self) -> InstructionCode {
        match self {
            Command::Ping => InstructionCode::Ping,
            Command::Read { .. } => InstructionCode::Read,
            Command::Write { .. } => InstructionCode::Write,
            Command::RegWrite { .. } => InstructionCode::RegWrite,
            Command::Action => InstructionCode::Action,
            Command::Reset => InstructionCode::Reset,
            Command::SyncWrite { .. } => InstructionCode::SyncWrite,
        }
    }

    /// For SYNC_WRITE, iterates over `(id, data)` blocks; empty for other commands.
    pub fn sync_entries(&self) -> impl Iterator<Item = (u8, &[u8])> + '_ {
        let (len, data): (usize, &[u8]) = match self {
            Command::SyncWrite { length, data, .. } => (*length as usize, data),
            _ => (0, &[]),
        };
        data.chunks_exact(len + 1)
            .filter_map(|c| c.split_first().map(|(id, d)| (*id, d)))
    }
}

/// An instruction packet (master → servo).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct InstructionPacket {
    /// Target ID (`0..=0xFD`) or [`BROADCAST_ID`].
    pub id: u8,
    /// The instruction.
    pub command: Command,
}

/// Why a packet could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// More than [`MAX_PARAMS`] parameters.
    TooManyParams {
        /// Parameter count.
        len: usize,
    },
    /// ID 0xFF is not an ID (it is the header byte).
    InvalidId,
    /// A SYNC_WRITE whose data is not a whole number of `1 + length` blocks, a WRITE without
    /// data, or a SYNC_WRITE with `length` 0.
    InvalidParams,
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferTooSmall { needed, available } => write!(
                f,
                "output buffer too small: packet needs {needed} bytes, {available} available"
            ),
            EncodeError::TooManyParams { len } => {
                write!(f, "{len} parameters exceed the maximum of {MAX_PARAMS}")
            }
            EncodeError::InvalidId => f.write_str("ID 0xFF is not a valid Dynamixel ID"),
            EncodeError::InvalidParams => f.write_str("invalid parameters for the instruction"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

/// Why bytes could not be decoded into a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// The checksum does not match.
    BadChecksum {
        /// Checksum computed over the received bytes.
        computed: u8,
        /// Checksum received.
        received: u8,
    },
    /// The packet ended early: idle line, or a new header inside a packet whose checksum then
    /// failed.
    Truncated {
        /// Packet length announced by the header, if known.
        expected: Option<usize>,
        /// Bytes received.
        got: usize,
    },
    /// LEN is below 2 or above `MAX_PARAMS + 2`.
    LengthInvalid {
        /// The LEN byte.
        len: u8,
    },
    /// Unknown instruction code (instruction decoder only).
    UnknownInstruction {
        /// The code.
        code: u8,
    },
    /// The parameters do not fit the instruction (wrong count, SYNC_WRITE not broadcast or not
    /// made of whole blocks).
    InvalidParams {
        /// The instruction.
        instruction: InstructionCode,
        /// Number of parameter bytes received.
        len: usize,
    },
    /// A status packet from the broadcast ID.
    InvalidId {
        /// The ID.
        id: u8,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DecodeError::BadChecksum { computed, received } => write!(
                f,
                "bad checksum: received 0x{received:02X}, computed 0x{computed:02X}"
            ),
            DecodeError::Truncated {
                expected: Some(e),
                got,
            } => write!(f, "truncated packet: {got} of {e} bytes received"),
            DecodeError::Truncated {
                expected: None,
                got,
            } => write!(f, "truncated packet: only {got} header bytes received"),
            DecodeError::LengthInvalid { len } => write!(
                f,
                "invalid length byte {len} (must be 2..={})",
                MAX_PARAMS + 2
            ),
            DecodeError::UnknownInstruction { code } => {
                write!(f, "unknown instruction 0x{code:02X}")
            }
            DecodeError::InvalidParams { instruction, len } => {
                write!(f, "invalid parameters for {instruction}: {len} byte(s)")
            }
            DecodeError::InvalidId { id } => write!(f, "invalid ID 0x{id:02X} in a status packet"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

#[cfg(feature = "defmt")]
impl defmt::Format for DecodeError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for EncodeError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// Writes `FF FF id len code params chk` into `out`.
pub fn encode_raw(id: u8, code: u8, params: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    encode_parts(id, code, &[], params, out)
}

/// Writes `FF FF id len code head… data… chk` into `out`: every packet's encoder, one copy.
fn encode_parts(
    id: u8,
    code: u8,
    head: &[u8],
    data: &[u8],
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if id == 0xFF {
        return Err(EncodeError::InvalidId);
    }
    let nparams = head.len() + data.len();
    if nparams > MAX_PARAMS {
        return Err(EncodeError::TooManyParams { len: nparams });
    }
    let total = 6 + nparams;
    let available = out.len();
    let pkt = out.get_mut(..total).ok_or(EncodeError::BufferTooSmall {
        needed: total,
        available,
    })?;
    let len = (nparams + 2) as u8;
    let mut sum = 0u8;
    for (i, d) in pkt.iter_mut().enumerate() {
        let b = match i {
            0 | 1 => 0xFF,
            2 => id,
            3 => len,
            4 => code,
            i => match head.get(i - 5) {
                Some(&b) => b,
                // The checksum byte is the last one (`data` ends one byte before it).
                None => data.get(i - 5 - head.len()).copied().unwrap_or(!sum),
            },
        };
        if i >= 2 {
            sum = sum.wrapping_add(b);
        }
        *d = b;
    }
    Ok(total)
}

impl InstructionPacket {
    /// PING `id`.
    pub fn ping(id: u8) -> Self {
        InstructionPacket {
            id,
            command: Command::Ping,
        }
    }

    /// READ `length` bytes at `address` of servo `id`.
    pub fn read(id: u8, address: u8, length: u8) -> Self {
        InstructionPacket {
            id,
            command: Command::Read { address, length },
        }
    }

    /// WRITE `data` at `address` of servo `id`.
    pub fn write(id: u8, address: u8, data: &[u8]) -> Result<Self, EncodeError> {
        let data = Vec::from_slice(data).map_err(|_| EncodeError::TooManyParams {
            len: data.len() + 1,
        })?;
        Ok(InstructionPacket {
            id,
            command: Command::Write { address, data },
        })
    }

    /// Broadcast SYNC_WRITE of `length` bytes at `address` to every `(id, data)` entry.
    pub fn sync_write(
        address: u8,
        length: u8,
        entries: &[(u8, &[u8])],
    ) -> Result<Self, EncodeError> {
        let mut data = Vec::new();
        for (id, d) in entries {
            if d.len() != length as usize {
                return Err(EncodeError::InvalidParams);
            }
            data.push(*id)
                .and_then(|_| data.extend_from_slice(d).map_err(|_| 0))
                .map_err(|_| EncodeError::TooManyParams {
                    len: 2 + entries.len() * (1 + length as usize),
                })?;
        }
        Ok(InstructionPacket {
            id: BROADCAST_ID,
            command: Command::SyncWrite {
                address,
                length,
                data,
            },
        })
    }

    /// Whether the servo answers this packet with a status packet, given its status return
    /// level (control table address 16): 0 = only PING is answered, 1 = PING and READ,
    /// 2 (default) = every instruction. A broadcast is never answered.
    pub fn expects_status(&self, status_return_level: u8) -> bool {
        if self.id == BROADCAST_ID {
            return false;
        }
        match self.command {
            Command::Ping => true,
            Command::Read { .. } => status_return_level >= 1,
            _ => status_return_level >= 2,
        }
    }

    /// Encodes into `out`; returns the packet length.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        let code = self.command.code() as u8;
        // The parameters: up to two leading bytes, then the data.
        let (head, n, data): ([u8; 2], usize, &[u8]) = match &self.command {
            Command::Ping | Command::Action | Command::Reset => ([0; 2], 0, &[]),
            Command::Read { address, length } => ([*address, *length], 2, &[]),
            Command::Write { address, data } | Command::RegWrite { address, data } => {
                if data.is_empty() {
                    return Err(EncodeError::InvalidParams);
                }
                ([*address, 0], 1, data)
            }
            Command::SyncWrite {
                address,
                length,
                data,
            } => {
                if *length == 0 || data.len() % (*length as usize + 1) != 0 || data.is_empty() {
                    return Err(EncodeError::InvalidParams);
                }
                ([*address, *length], 2, data)
            }
        };
        encode_parts(self.id, code, head.get(..n).unwrap_or(&[]), data, out)
    }

    /// Types a raw packet.
    pub fn from_raw(raw: &RawPacket) -> Result<Self, DecodeError> {
        Self::from_parts(raw.id, raw.code, &raw.params)
    }

    /// Types an ID, an instruction code and parameters.
    pub fn from_parts(id: u8, code: u8, p: &[u8]) -> Result<Self, DecodeError> {
        let instruction =
            InstructionCode::from_code(code).ok_or(DecodeError::UnknownInstruction { code })?;
        let bad = DecodeError::InvalidParams {
            instruction,
            len: p.len(),
        };
        let command = match (instruction, p) {
            (InstructionCode::Ping, []) => Command::Ping,
            (InstructionCode::Action, []) => Command::Action,
            (InstructionCode::Reset, []) => Command::Reset,
            (InstructionCode::Read, [address, length]) => Command::Read {
                address: *address,
                length: *length,
            },
            (InstructionCode::Write, [address, data @ ..]) if !data.is_empty() => Command::Write {
                address: *address,
                data: Vec::from_slice(data).map_err(|_| bad)?,
            },
            (InstructionCode::RegWrite, [address, data @ ..]) if !data.is_empty() => {
                Command::RegWrite {
                    address: *address,
                    data: Vec::from_slice(data).map_err(|_| bad)?,
                }
            }
            (InstructionCode::SyncWrite, [address, length, data @ ..])
                if id == BROADCAST_ID
                    && *length > 0
                    && !data.is_empty()
                    && data.len() % (*length as usize + 1) == 0 =>
            {
                Command::SyncWrite {
                    address: *address,
                    length: *length,
                    data: Vec::from_slice(data).map_err(|_| bad)?,
                }
            }
            _ => return Err(bad),
        };
        Ok(InstructionPacket { id, command })
    }
}

impl fmt::Display for InstructionPacket {
    /// `→7 WRITE @30 [00 02]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.id == BROADCAST_ID {
            write!(f, "→ALL {}", self.command.code())?;
        } else {
            write!(f, "→{} {}", self.id, self.command.code())?;
        }
        match &self.command {
            Command::Read { address, length } => write!(f, " @{address} len={length}"),
            Command::Write { address, data } | Command::RegWrite { address, data } => {
                write!(f, " @{address} ")?;
                hex_list(f, data)
            }
            Command::SyncWrite {
                address, length, ..
            } => {
                write!(f, " @{address} len={length}")?;
                for (id, d) in self.command.sync_entries() {
                    write!(f, " {id}:")?;
                    hex_list(f, d)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

fn hex_list(f: &mut fmt::Formatter<'_>, d: &[u8]) -> fmt::Result {
    f.write_str("[")?;
    for (i, b) in d.iter().enumerate() {
        if i > 0 {
            f.write_str(" ")?;
        }
        write!(f, "{b:02X}")?;
    }
    f.write_str("]")
}

/// Status error bits (status packet byte 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ErrorFlags(u8);

impl ErrorFlags {
    /// No error.
    pub const NONE: ErrorFlags = ErrorFlags(0);
    /// b0: input voltage out of the limits.
    pub const INPUT_VOLTAGE: ErrorFlags = ErrorFlags(1 << 0);
    /// b1: goal position outside the angle limits.
    pub const ANGLE_LIMIT: ErrorFlags = ErrorFlags(1 << 1);
    /// b2: temperature above the limit.
    pub const OVERHEATING: ErrorFlags = ErrorFlags(1 << 2);
    /// b3: command out of range.
    pub const RANGE: ErrorFlags = ErrorFlags(1 << 3);
    /// b4: checksum of the instruction packet incorrect.
    pub const CHECKSUM: ErrorFlags = ErrorFlags(1 << 4);
    /// b5: the load cannot be controlled with the set torque.
    pub const OVERLOAD: ErrorFlags = ErrorFlags(1 << 5);
    /// b6: undefined instruction, or ACTION without REG_WRITE.
    pub const INSTRUCTION: ErrorFlags = ErrorFlags(1 << 6);

    const NAMES: [(ErrorFlags, &'static str); 7] = [
        (Self::INPUT_VOLTAGE, "input_voltage"),
        (Self::ANGLE_LIMIT, "angle_limit"),
        (Self::OVERHEATING, "overheating"),
        (Self::RANGE, "range"),
        (Self::CHECKSUM, "checksum"),
        (Self::OVERLOAD, "overload"),
        (Self::INSTRUCTION, "instruction"),
    ];

    /// Keeps every bit (bit 7 is reserved but preserved).
    pub const fn from_bits_retain(bits: u8) -> Self {
        ErrorFlags(bits)
    }

    /// The raw byte.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// `true` if no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// `true` if all bits of `other` are set.
    pub const fn contains(self, other: ErrorFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: ErrorFlags) {
        self.0 |= other.0;
    }

    /// Clears the bits of `other`.
    pub fn remove(&mut self, other: ErrorFlags) {
        self.0 &= !other.0;
    }

    /// Names of the set bits.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .into_iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| n)
    }
}

impl core::ops::BitOr for ErrorFlags {
    type Output = ErrorFlags;
    fn bitor(self, rhs: ErrorFlags) -> ErrorFlags {
        ErrorFlags(self.0 | rhs.0)
    }
}

impl core::ops::BitOrAssign for ErrorFlags {
    fn bitor_assign(&mut self, rhs: ErrorFlags) {
        self.0 |= rhs.0;
    }
}

impl fmt::Display for ErrorFlags {
    /// `overload|checksum`, or `ok`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("ok");
        }
        let mut first = true;
        for n in self.names() {
            if !first {
                f.write_str("|")?;
            }
            f.write_str(n)?;
            first = false;
        }
        if self.0 & 0x80 != 0 {
            if !first {
                f.write_str("|")?;
            }
            f.write_str("bit7")?;
        }
        Ok(())
    }
}

/// A status packet (servo → master).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct StatusPacket {
    /// The answering servo's ID.
    pub id: u8,
    /// Error bits.
    pub error: ErrorFlags,
    /// Parameters (the data of a READ; empty otherwise).
    pub params: Vec<u8, MAX_PARAMS>,
}

impl StatusPacket {
    /// A status without parameters.
    pub fn new(id: u8, error: ErrorFlags) -> Self {
        StatusPacket {
            id,
            error,
            params: Vec::new(),
        }
    }

    /// A status carrying READ data.
    pub fn with_params(id: u8, error: ErrorFlags, params: &[u8]) -> Result<Self, EncodeError> {
        Ok(StatusPacket {
            id,
            error,
            params: Vec::from_slice(params)
                .map_err(|_| EncodeError::TooManyParams { len: params.len() })?,
        })
    }

    /// Little-endian u16 at parameter offset `i` (e.g. a 2-byte register read).
    pub fn param_u16(&self, i: usize) -> Option<u16> {
        let lo = *self.params.get(i)?;
        let hi = *self.params.get(i + 1)?;
        Some(u16::from_le_bytes([lo, hi]))
    }

    /// Encodes into `out`; returns the packet length.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        encode_parts(self.id, self.error.bits(), &[], &self.params, out)
    }

    /// Types a raw packet.
    pub fn from_raw(raw: &RawPacket) -> Result<Self, DecodeError> {
        Self::from_parts(raw.id, raw.code, &raw.params)
    }

    /// Types an ID, an error byte and parameters.
    // Boards: out of line, writing its result where the decoder's caller wants it.
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub fn from_parts(id: u8, code: u8, params: &[u8]) -> Result<Self, DecodeError> {
        if id == BROADCAST_ID {
            return Err(DecodeError::InvalidId { id });
        }
        Ok(StatusPacket {
            id,
            error: ErrorFlags::from_bits_retain(code),
            params: Vec::from_slice(params).unwrap_or_default(),
        })
    }
}

impl fmt::Display for StatusPacket {
    /// `←7 ok [00 02]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "←{} {}", self.id, self.error)?;
        if !self.params.is_empty() {
            f.write_str(" ")?;
            hex_list(f, &self.params)?;
        }
        Ok(())
    }
}

pub use stream_core::{Span, Stats};

/// A packet with a valid header, length and checksum (instruction or status, untyped).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawPacket {
    /// ID byte.
    pub id: u8,
    /// Instruction code (instruction packet) or error byte (status packet).
    pub code: u8,
    /// Parameters.
    pub params: Vec<u8, MAX_PARAMS>,
    /// Where the packet was in the input stream.
    pub span: Span,
}

/// Dynamixel 1.0 framing, as the shared resync core ([`stream_core`]) sees it:
/// `FF FF ID LEN`, then `LEN` bytes (instruction or error, parameters, checksum).
#[derive(Debug, Clone, Copy)]
pub struct DynamixelFraming;

/// Header length: `FF FF ID LEN`.
pub const HEADER_LEN: usize = 4;

impl Framing for DynamixelFraming {
    type Error = DecodeError;
    const SYNC0: u8 = 0xFF;
    const HEADER_LEN: usize = HEADER_LEN;
    const LEN_MIN: u8 = 2;
    const LEN_MAX: u8 = (MAX_PARAMS + 2) as u8;
    const LEN_EXTRA: usize = HEADER_LEN;

    #[inline]
    fn sync(data: &[u8]) -> Sync {
        match data {
            [_] | [_, 0xFF] => Sync::Partial,
            // FF FF then ID: an ID of 0xFF means the header starts one byte later.
            [_, 0xFF, 0xFF, ..] => Sync::Invalid,
            [_, 0xFF, ..] => Sync::Valid,
            _ => Sync::Invalid,
        }
    }

    #[inline]
    fn resync_point(pair: [u8; 2]) -> bool {
        pair == HEADER
    }

    #[inline]
    fn verify(pkt: &[u8]) -> Result<(), (u32, u32)> {
        let (content, chk) = pkt.split_at(pkt.len().saturating_sub(1));
        let received = chk.first().copied().unwrap_or(0);
        let mut sum = 0u8;
        for &b in content.get(2..).unwrap_or(&[]) {
            sum = sum.wrapping_add(b);
        }
        let computed = !sum;
        if computed == received {
            Ok(())
        } else {
            Err((computed.into(), received.into()))
        }
    }
}

impl From<FramingError> for DecodeError {
    #[inline]
    fn from(e: FramingError) -> Self {
        match e {
            // Both come from `DynamixelFraming::verify`: 8-bit values.
            FramingError::Checksum { computed, received } => DecodeError::BadChecksum {
                computed: computed as u8,
                received: received as u8,
            },
            FramingError::Length { len } => DecodeError::LengthInvalid { len },
            FramingError::Truncated { expected, got } => DecodeError::Truncated { expected, got },
            // Never produced: protocol 1.0 has no version in its header (`sync` never
            // reports one). A sync-level rejection reads as a header cut short.
            FramingError::Version { .. } => DecodeError::Truncated {
                expected: None,
                got: 2,
            },
        }
    }
}

/// A packet with a valid header, length and checksum, borrowed from the decoder's buffer
/// (valid until the next call to the decoder): what [`PacketDecoder::push`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawPacketRef<'a>(pub stream_core::Frame<'a, DynamixelFraming>);

impl<'a> RawPacketRef<'a> {
    /// ID byte.
    #[inline]
    pub fn id(&self) -> u8 {
        self.0.byte(2)
    }

    /// Instruction code (instruction packet) or error byte (status packet).
    #[inline]
    pub fn code(&self) -> u8 {
        self.0.byte(4)
    }

    /// Parameters.
    #[inline]
    pub fn params(&self) -> &'a [u8] {
        let b = self.0.bytes();
        b.get(5..b.len().saturating_sub(1)).unwrap_or(&[])
    }

    /// The whole packet on the wire.
    #[inline]
    pub fn bytes(&self) -> &'a [u8] {
        self.0.bytes()
    }

    /// Where the packet was in the input stream.
    #[inline]
    pub fn span(&self) -> Span {
        self.0.span()
    }

    /// An owned copy.
    pub fn to_owned(&self) -> RawPacket {
        RawPacket {
            id: self.id(),
            code: self.code(),
            params: Vec::from_slice(self.params()).unwrap_or_default(),
            span: self.span(),
        }
    }
}

type RawEvent<'a> = Result<RawPacketRef<'a>, DecodeError>;

#[inline(always)]
fn wrap(e: stream_core::Event<'_, DynamixelFraming>) -> RawEvent<'_> {
    e.map(RawPacketRef)
}

/// Streaming byte-at-a-time decoder of raw packets, shared by [`InstructionDecoder`] and
/// [`StatusDecoder`]: the shared resync core ([`stream_core::StreamDecoder`]) over
/// [`DynamixelFraming`], the same core as the bus decoder. Resynchronises after garbage by
/// rescanning from the byte after a failed header; after any event call [`poll`](Self::poll)
/// until `None`; [`idle`](Self::idle) reports a partial packet as truncated.
#[derive(Clone, Default)]
pub struct PacketDecoder {
    core: StreamDecoder<DynamixelFraming, MAX_PACKET>,
}

impl fmt::Debug for PacketDecoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PacketDecoder")
            .field("buffered", &self.core.buffered().len())
            .field("base", &self.core.stream_offset())
            .finish()
    }
}

impl PacketDecoder {
    /// A decoder at stream offset 0.
    pub const fn new() -> Self {
        PacketDecoder {
            core: StreamDecoder::new(),
        }
    }

    /// The shared core.
    pub fn core(&self) -> &StreamDecoder<DynamixelFraming, MAX_PACKET> {
        &self.core
    }

    /// Forgets any partial packet.
    pub fn reset(&mut self) {
        self.core.reset()
    }

    /// Span of the last event.
    pub fn last_span(&self) -> Span {
        self.core.last_span()
    }

    /// Stream offset of the next byte.
    pub fn stream_offset(&self) -> u64 {
        self.core.stream_offset()
    }

    /// Bytes currently buffered.
    pub fn buffered(&self) -> &[u8] {
        self.core.buffered()
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        self.core.stats()
    }

    /// Feeds one byte.
    #[inline(always)]
    pub fn push(&mut self, byte: u8) -> Option<RawEvent<'_>> {
        self.core.push(byte).map(wrap)
    }

    /// The line went idle: a partial packet is reported as truncated.
    pub fn idle(&mut self) -> Option<RawEvent<'_>> {
        self.core.idle().map(wrap)
    }

    /// Further events revealed by the last input.
    #[inline(always)]
    pub fn poll(&mut self) -> Option<RawEvent<'_>> {
        self.core.poll().map(wrap)
    }

    /// Feeds a slice and calls `f` for every event (borrowed packets, no copy).
    #[inline]
    pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(RawEvent<'_>)) {
        self.core.feed(bytes, |e| f(wrap(e)))
    }

    /// [`feed`](Self::feed), then the line goes idle.
    pub fn feed_all(&mut self, bytes: &[u8], mut f: impl FnMut(RawEvent<'_>)) {
        self.core.feed_all(bytes, |e| f(wrap(e)))
    }

    /// Feeds a slice and iterates over every event as owned [`RawPacket`]s.
    pub fn events<'a>(
        &'a mut self,
        bytes: &'a [u8],
    ) -> stream_core::Events<'a, DynamixelFraming, MAX_PACKET, RawPacket> {
        self.core.events(bytes, |f| Ok(RawPacketRef(f).to_owned()))
    }

    pub(crate) fn core_mut(&mut self) -> &mut StreamDecoder<DynamixelFraming, MAX_PACKET> {
        &mut self.core
    }
}

macro_rules! typed_decoder {
    ($(#[$m:meta])* $name:ident => $out:ty) => {
        $(#[$m])*
        #[derive(Debug, Clone, Default)]
        pub struct $name {
            raw: PacketDecoder,
        }

        impl $name {
            /// A decoder at stream offset 0.
            pub const fn new() -> Self {
                $name { raw: PacketDecoder::new() }
            }

            /// The raw layer (spans).
            pub fn raw(&self) -> &PacketDecoder {
                &self.raw
            }

            /// Forgets any partial packet.
            pub fn reset(&mut self) {
                self.raw.reset()
            }

            #[inline(always)]
            fn typed(p: RawPacketRef<'_>) -> Result<$out, DecodeError> {
                <$out>::from_parts(p.id(), p.code(), p.params())
            }

            /// Feeds one byte.
            #[inline]
            pub fn push(&mut self, byte: u8) -> Option<Result<$out, DecodeError>> {
                if self.raw.core_mut().push_fast(byte) {
                    return None;
                }
                self.step(stream_core::Input::Byte(byte))
            }

            /// The line went idle.
            pub fn idle(&mut self) -> Option<Result<$out, DecodeError>> {
                self.step(stream_core::Input::Idle)
            }

            /// Further events revealed by the last input.
            #[inline]
            pub fn poll(&mut self) -> Option<Result<$out, DecodeError>> {
                // Hosts: the check inline (callers poll after every byte). Boards: `step`
                // checks.
                if cfg!(target_pointer_width = "64") && !self.raw.core().poll_due() {
                    return None;
                }
                self.step(stream_core::Input::Poll)
            }

            /// Everything but the fast path of `push`: one copy of the typing on the boards.
            #[cfg_attr(target_pointer_width = "64", inline)]
            #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
            fn step(&mut self, input: stream_core::Input) -> Option<Result<$out, DecodeError>> {
                let r = self.raw.core_mut().step(input)?;
                Some(r.and_then(|f| Self::typed(RawPacketRef(f))))
            }

            /// Feeds a slice and calls `f` for every event.
            #[inline]
            pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(Result<$out, DecodeError>)) {
                self.raw.feed(bytes, |r| f(r.and_then(Self::typed)))
            }

            /// Feeds a slice, then signals idle, and calls `f` for every event.
            pub fn feed_all(&mut self, bytes: &[u8], mut f: impl FnMut(Result<$out, DecodeError>)) {
                self.raw.feed_all(bytes, |r| f(r.and_then(Self::typed)))
            }

            /// Feeds a slice and iterates over every event.
            pub fn events<'a>(
                &'a mut self,
                bytes: &'a [u8],
            ) -> stream_core::Events<'a, DynamixelFraming, MAX_PACKET, $out> {
                self.raw.core_mut().events(bytes, |f| Self::typed(RawPacketRef(f)))
            }

            /// Counters of the raw layer.
            pub fn stats(&self) -> Stats {
                self.raw.stats()
            }

            /// Span of the last event.
            pub fn last_span(&self) -> Span {
                self.raw.last_span()
            }
        }
    };
}

typed_decoder!(
    /// Decodes instruction packets (what an AX-12, or its emulator, receives).
    InstructionDecoder => InstructionPacket
);
typed_decoder!(
    /// Decodes status packets (what the MF board receives from its AX-12s).
    StatusDecoder => StatusPacket
);
