//! The instruction set, defined once in the [`instructions!`] table below.
//!
//! The table generates, for every instruction:
//! - a variant of the [`Instruction`] code enum and of the typed [`Message`] enum;
//! - the payload struct (for `fields` entries; `custom` entries have a hand-written struct and
//!   codec further down, e.g. [`MoveServos`]) with its encoder and decoder;
//! - its [`InstructionInfo`] metadata (name, code, payload layout, who sends, to whom, the
//!   expected answer, description), from which `specs/protocol.md` is rendered.
//!
//! Units: distances in mm (`i16`, the table is 3000 × 2000 mm), angles in milliradians (`i16`,
//! counter-clockwise positive, 0 = +X axis), speeds in mm/s and mrad/s, accelerations in mm/s²
//! and mrad/s², durations in ms, voltages in mV, PID gains in Q16.16 fixed point (`i32`, value ×
//! 65536).

use core::fmt;

use heapless::Vec;

use crate::address::{GlobalServoId, Nodes};
use crate::wire::{
    values_in, wire_enum, EncodeError, Field, FieldShape, Layout, PackedField, PayloadError,
    Reader, Shape, Values, Writer, MAX_VALUES,
};
use crate::MAX_PAYLOAD;

/// Description of one payload field, for the specification and for tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldInfo {
    /// Field name.
    pub name: &'static str,
    /// Rust type as written in the table (`u16`, `MotionState`, `[u16; 4]`, ...).
    pub ty: &'static str,
    /// Encoded size in bytes; 0 for a variable-length tail.
    pub size: usize,
    /// Unit (`mm`, `mrad`, `ms`, `mV`, ...) or `""`.
    pub unit: &'static str,
    /// Description.
    pub doc: &'static str,
    /// `true` for the fields of a repeated group (one entry per element).
    pub repeated: bool,
    /// For enum fields: `(code, name, description)` of every value.
    pub values: &'static [(u8, &'static str, &'static str)],
}

/// Metadata of one instruction (one row of the table).
#[derive(Debug, Clone, Copy)]
pub struct InstructionInfo {
    /// The instruction.
    pub instruction: Instruction,
    /// Its name.
    pub name: &'static str,
    /// Its wire code.
    pub code: u8,
    /// Payload layout, in wire order.
    pub fields: &'static [FieldInfo],
    /// Minimum payload length in bytes.
    pub min_len: usize,
    /// Maximum payload length in bytes.
    pub max_len: usize,
    /// Node kinds that may send it.
    pub from: Nodes,
    /// Node kinds it may be addressed to (including `Nodes::BROADCAST`).
    pub to: Nodes,
    /// What the addressee answers.
    pub answer: &'static str,
    /// Description.
    pub doc: &'static str,
}

/// A typed payload: one per instruction.
pub trait Payload: Sized {
    /// The instruction this payload belongs to.
    const INSTRUCTION: Instruction;
    /// Payload layout.
    const LAYOUT: &'static [FieldInfo];
    /// Minimum encoded length.
    const MIN_LEN: usize;
    /// Maximum encoded length.
    const MAX_LEN: usize;
    /// A fixed layout, as the table-driven decoder reads it ([`Reader::fields`], from the
    /// packed table of every layout); empty for the payloads with a hand-written decoder.
    const FIELDS: &'static [FieldShape] = &[];
    /// Appends the payload bytes.
    fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError>;
    /// Reads the payload; the caller checks with [`Reader::finish`] that no error was
    /// recorded and nothing is left (on an error the value is a placeholder).
    fn decode(r: &mut Reader<'_>) -> Self;
    /// [`decode`](Self::decode) into `out`, replacing it: the large payloads override it to
    /// fill `out` in place, so a message is decoded where it is wanted, without a copy.
    #[inline(always)]
    fn decode_into(r: &mut Reader<'_>, out: &mut Self) {
        *out = Self::decode(r);
    }
}

/// Test-only generator of arbitrary valid values (proptest).
#[cfg(test)]
pub(crate) trait Arb: Sized + fmt::Debug {
    fn arb() -> proptest::strategy::BoxedStrategy<Self>;
}

macro_rules! payload_struct {
    (fields $name:ident [$($doc:literal)*] { $( $fname:ident : $fty:ty [$unit:literal, $fdoc:literal] ),* $(,)? }) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub struct $name {
            $( #[doc = concat!($fdoc, " (", $unit, ")")] pub $fname: $fty, )*
        }

        impl Payload for $name {
            const INSTRUCTION: Instruction = Instruction::$name;
            const LAYOUT: &'static [FieldInfo] = &[ $( FieldInfo {
                name: stringify!($fname),
                ty: stringify!($fty),
                size: <$fty as Field>::SIZE,
                unit: $unit,
                doc: $fdoc,
                repeated: false,
                values: <$fty as Field>::VALUES,
            }, )* ];
            const MIN_LEN: usize = 0 $( + <$fty as Field>::SIZE )*;
            const MAX_LEN: usize = Self::MIN_LEN;
            #[allow(unused_variables)]
            fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
                $( Field::put(&self.$fname, w)?; )*
                Ok(())
            }
            const FIELDS: &'static [FieldShape] = &[ $( FieldShape {
                name: stringify!($fname),
                shape: <$fty as Field>::SHAPE,
            }, )* ];
            fn decode(r: &mut Reader<'_>) -> Self {
                Self::from_values(&r.fields(Instruction::$name.fields()))
            }
        }

        impl $name {
            /// The payload read field by field: straight-line code, the hosts' decoder.
            #[allow(unused_variables, dead_code)]
            #[inline(always)]
            fn decode_by_field(r: &mut Reader<'_>) -> Self {
                $name { $( $fname: <$fty as Field>::get(r, stringify!($fname)), )* }
            }
        }

        impl $name {
            const _FITS: () = assert!(values_in(<$name as Payload>::FIELDS) <= MAX_VALUES);

            /// The payload from the values of its layout (checked by [`Reader::fields`]).
            #[allow(unused_variables, unused_mut, clippy::let_unit_value)]
            #[inline(always)]
            fn from_values(v: &Values) -> Self {
                let () = Self::_FITS;
                let mut k = 0;
                $name { $( $fname: <$fty as Field>::from_values(v, &mut k), )* }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(stringify!($name))?;
                $( write!(f, concat!(" ", stringify!($fname), "={}"), DisplayField(&self.$fname))?; )*
                Ok(())
            }
        }

        #[cfg(test)]
        impl Arb for $name {
            fn arb() -> proptest::strategy::BoxedStrategy<Self> {
                use proptest::strategy::{Just, Strategy};
                (Just(()), $( <$fty as Arb>::arb(), )*)
                    .prop_map(|(_, $($fname,)*)| $name { $($fname),* })
                    .boxed()
            }
        }
    };
    (custom $name:ident [$($doc:literal)*] { }) => {};
}

/// The decoding of one payload in `Message::decode_payload`: from the values already read
/// for a fixed layout, with its hand-written decoder otherwise.
macro_rules! payload_decode {
    (fields $name:ident, $r:ident, $v:ident, $out:ident) => {
        *$out = Message::$name($name::from_values(&$v))
    };
    (by_field fields $name:ident, $r:ident, $out:ident) => {
        *$out = Message::$name($name::decode_by_field(&mut $r))
    };
    (by_field custom $name:ident, $r:ident, $out:ident) => {
        payload_decode!(custom $name, $r, v, $out)
    };
    (custom $name:ident, $r:ident, $v:ident, $out:ident) => {{
        // In place: the message's payload is filled where it lies (no copy of it).
        *$out = Message::$name($name::default());
        if let Message::$name(p) = $out {
            <$name as Payload>::decode_into(&mut $r, p);
        }
    }};
}

macro_rules! instructions {
    ( $(
        $(#[doc = $doc:literal])*
        $code:literal $name:ident {
            from: $from:expr,
            to: $to:expr,
            answer: $answer:literal,
            $kind:ident { $($body:tt)* }
        }
    )* ) => {
        /// Instruction codes (the byte after the source address).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[repr(u8)]
        #[non_exhaustive]
        pub enum Instruction { $( $(#[doc = $doc])* $name = $code, )* }

        impl Instruction {
            /// Every instruction, in table order.
            pub const ALL: &'static [Instruction] = &[ $( Instruction::$name, )* ];

            /// Decodes an instruction code; `None` if unknown.
            // Hosts: a match (speed). Boards: a search of the table (flash).
            #[cfg(target_pointer_width = "64")]
            pub const fn from_code(code: u8) -> Option<Instruction> {
                Self::from_code_by_match(code)
            }
            /// Decodes an instruction code; `None` if unknown.
            #[cfg(not(target_pointer_width = "64"))]
            pub const fn from_code(code: u8) -> Option<Instruction> {
                Self::from_code_by_search(code)
            }

            #[cfg_attr(not(any(test, target_pointer_width = "64")), allow(dead_code))]
            pub(crate) const fn from_code_by_match(code: u8) -> Option<Instruction> {
                match code { $( $code => Some(Instruction::$name), )* _ => None }
            }

            #[cfg_attr(all(not(test), target_pointer_width = "64"), allow(dead_code))]
            pub(crate) const fn from_code_by_search(code: u8) -> Option<Instruction> {
                let mut i = 0;
                while i < Instruction::ALL.len() {
                    if Instruction::ALL[i] as u8 == code {
                        return Some(Instruction::ALL[i]);
                    }
                    i += 1;
                }
                None
            }

            /// The wire code.
            pub const fn code(self) -> u8 { self as u8 }

            /// The instruction's name.
            pub const fn name(self) -> &'static str {
                match self { $( Instruction::$name => stringify!($name), )* }
            }

            /// Node kinds that may send it (`info().from`, without the rest of the row: a
            /// board that routes on it carries a byte per instruction, not the table's texts).
            pub const fn senders(self) -> Nodes {
                match self { $( Instruction::$name => $from, )* }
            }

            /// Node kinds it may be addressed to, including `Nodes::BROADCAST` (`info().to`,
            /// without the rest of the row).
            pub const fn addressees(self) -> Nodes {
                match self { $( Instruction::$name => $to, )* }
            }

            /// The fixed layout of its payload ([`Payload::FIELDS`]), from the packed table
            /// (the hosts decode field by field and read it only in tests and
            /// [`Payload::decode`]). Boards: out of line, so that the decoder makes one call for
            /// every instruction.
            #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
            fn fields(self) -> Layout {
                let mut i = 0;
                let mut fields: &'static [PackedField] = &[];
                while let Some(&instruction) = Instruction::ALL.get(i) {
                    if instruction as u8 == self as u8 {
                        let (start, len) = FIELD_SPANS.get(i).copied().unwrap_or((0, 0));
                        let (start, len) = (usize::from(start), usize::from(len));
                        fields = ALL_FIELDS.get(start..start + len).unwrap_or(&[]);
                        break;
                    }
                    i += 1;
                }
                Layout { fields, names: FIELD_NAMES }
            }

            #[cfg(test)]
            pub(crate) fn fields_by_match(self) -> &'static [FieldShape] {
                match self { $( Instruction::$name => <$name as Payload>::FIELDS, )* }
            }

            #[cfg(test)]
            pub(crate) fn fields_by_table(self) -> Layout {
                self.fields()
            }

            /// Its row of the table.
            pub const fn info(self) -> &'static InstructionInfo {
                match self { $( Instruction::$name => const { &INFO_TABLE[Instruction::$name.index()] }, )* }
            }

            const fn index(self) -> usize {
                let mut i = 0;
                while i < Instruction::ALL.len() {
                    if Instruction::ALL[i] as u8 == self as u8 { return i; }
                    i += 1;
                }
                0
            }
        }

        impl fmt::Display for Instruction {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.name()) }
        }

        const INFO_TABLE: &[InstructionInfo] = &[ $( InstructionInfo {
            instruction: Instruction::$name,
            name: stringify!($name),
            code: $code,
            fields: <$name as Payload>::LAYOUT,
            min_len: <$name as Payload>::MIN_LEN,
            max_len: <$name as Payload>::MAX_LEN,
            from: $from,
            to: $to,
            answer: $answer,
            doc: concat!($($doc, "\n"),*),
        }, )* ];

        /// Every fixed layout in one table, in table order, a layout already in it stored
        /// once (a board's decoder reads its instruction's slice: no per-instruction
        /// pointers).
        const PACKED: (
            [FieldShape; FIELDS_TOTAL],
            [(u8, u8); Instruction::ALL.len()],
            usize,
        ) = crate::wire::pack(&[ $( <$name as Payload>::FIELDS, )* ]);
        const FIELDS_TOTAL: usize = crate::wire::total_len(&[ $( <$name as Payload>::FIELDS, )* ]);
        /// The names of `PACKED`'s fields in one string, each stored once.
        const NAME_BYTES: ([u8; crate::wire::names_len(&PACKED.0, PACKED.2)], usize) =
            crate::wire::pack_names(&PACKED.0, PACKED.2);
        const NAMES_ARRAY: [u8; NAME_BYTES.1] = crate::wire::prefix_bytes(&NAME_BYTES.0);
        const FIELD_NAMES: &str = crate::wire::names_str(&NAMES_ARRAY);
        /// `PACKED`'s fields, 6 bytes each (their names in `FIELD_NAMES`).
        static ALL_FIELDS: [PackedField; PACKED.2] =
            crate::wire::pack_fields(&PACKED.0, &NAMES_ARRAY);
        /// `(start, len)` of each instruction's layout in `ALL_FIELDS`, in table order.
        static FIELD_SPANS: [(u8, u8); Instruction::ALL.len()] = PACKED.1;

        /// The whole instruction table, in table order (codes ascending).
        pub const INSTRUCTIONS: &[InstructionInfo] = INFO_TABLE;

        $( payload_struct!($kind $name [$($doc)*] { $($body)* }); )*

        /// A typed message: an instruction with its decoded payload.
        #[derive(Debug, Clone, PartialEq, Eq)]
        #[non_exhaustive]
        pub enum Message { $( $(#[doc = $doc])* $name($name), )* }

        $( impl From<$name> for Message {
            fn from(p: $name) -> Message { Message::$name(p) }
        } )*

        impl Message {
            /// The message's instruction.
            pub fn instruction(&self) -> Instruction {
                match self { $( Message::$name(_) => Instruction::$name, )* }
            }

            /// Writes the payload into `out` and returns its length.
            pub fn encode_payload(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
                let mut w = Writer::new(out);
                self.write_payload(&mut w)?;
                Ok(w.len())
            }

            /// Appends the payload to `w`.
            pub(crate) fn write_payload(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
                match self { $( Message::$name(p) => p.encode(w)?, )* }
                Ok(())
            }

            /// Decodes the payload of instruction `instruction`. The whole payload must be used.
            pub fn decode_payload(instruction: Instruction, payload: &[u8]) -> Result<Message, PayloadError> {
                let mut m = Message::NothingToSend(NothingToSend {});
                Message::decode_payload_into(instruction, payload, &mut m)?;
                Ok(m)
            }

            /// [`decode_payload`](Self::decode_payload) into `out` (a placeholder on an error):
            /// each instruction writes its message in place.
            // Hosts: field by field, straight-line code (speed). Boards: one copy, the fixed
            // layouts read by one table-driven call (flash). A test checks they agree.
            #[cfg_attr(target_pointer_width = "64", inline)]
            #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
            pub fn decode_payload_into(
                instruction: Instruction,
                payload: &[u8],
                out: &mut Message,
            ) -> Result<(), PayloadError> {
                #[cfg(target_pointer_width = "64")]
                return Self::decode_by_field(instruction, payload, out);
                #[cfg(not(target_pointer_width = "64"))]
                return Self::decode_by_table(instruction, payload, out);
            }

            #[cfg_attr(all(not(test), target_pointer_width = "64"), allow(dead_code))]
            #[inline(always)]
            pub(crate) fn decode_by_table(
                instruction: Instruction,
                payload: &[u8],
                out: &mut Message,
            ) -> Result<(), PayloadError> {
                let mut r = Reader::new(payload);
                // Fixed layouts: one table-driven read, then construction without error paths.
                let v = r.fields(instruction.fields());
                match instruction { $( Instruction::$name => payload_decode!($kind $name, r, v, out), )* }
                r.finish()
            }

            #[cfg_attr(not(any(test, target_pointer_width = "64")), allow(dead_code))]
            #[inline(always)]
            pub(crate) fn decode_by_field(
                instruction: Instruction,
                payload: &[u8],
                out: &mut Message,
            ) -> Result<(), PayloadError> {
                let mut r = Reader::new(payload);
                match instruction { $( Instruction::$name => payload_decode!(by_field $kind $name, r, out), )* }
                r.finish()
            }
        }

        impl fmt::Display for Message {
            /// One trace line, e.g. `MoveServos 1000ms [12→12546 τ0, 17→512 τ200]`.
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                match self { $( Message::$name(p) => fmt::Display::fmt(p, f), )* }
            }
        }

        #[cfg(test)]
        impl Message {
            /// Arbitrary valid messages of one instruction.
            pub(crate) fn arb_for(i: Instruction) -> proptest::strategy::BoxedStrategy<Message> {
                use proptest::strategy::Strategy;
                match i { $( Instruction::$name => <$name as Arb>::arb().prop_map(Message::$name).boxed(), )* }
            }
        }
    };
}

/// Formats a field value in trace lines (arrays as `[a, b, c]`).
struct DisplayField<'a, T>(&'a T);

impl<T: Field> fmt::Display for DisplayField<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt_trace(f)
    }
}

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    const SIZE: usize = T::SIZE * N;
    const WIRE_TYPE: &'static str = "array";
    fn put(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        for v in self {
            v.put(w)?;
        }
        Ok(())
    }
    fn fmt_trace(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, v) in self.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            v.fmt_trace(f)?;
        }
        f.write_str("]")
    }
    fn get(r: &mut Reader<'_>, field: &'static str) -> Self {
        let mut out = [T::default(); N];
        for v in out.iter_mut() {
            *v = T::get(r, field);
        }
        out
    }
    const SHAPE: Shape = Shape {
        count: T::SHAPE.count * N as u8,
        ..T::SHAPE
    };
    #[inline(always)]
    fn from_values(v: &Values, k: &mut usize) -> Self {
        let mut out = [T::default(); N];
        for x in out.iter_mut() {
            *x = T::from_values(v, k);
        }
        out
    }
}

const IA: Nodes = Nodes::IA;
const MF: Nodes = Nodes::MF;
const POWER: Nodes = Nodes::POWER;
const BROADCAST: Nodes = Nodes::BROADCAST;
const BOARDS: Nodes = Nodes::BOARDS;

// ---------------------------------------------------------------------------------------------
// THE TABLE. Codes are grouped by subsystem: 0x0_ bus control, 0x1_ servos, 0x2_ motion,
// 0x3_ inputs/outputs, 0x4_ power, 0x5_ match, 0x6_ match log.
// ---------------------------------------------------------------------------------------------
instructions! {
    /// The IA grants the addressed board the bus: the board sends up to `budget` queued frames
    /// back to back (each one is addressed to the IA), and ends with `NothingToSend` if its queue
    /// empties before the budget is used. An empty queue answers `NothingToSend` alone.
    0x01 Poll {
        from: IA,
        to: BOARDS,
        answer: "1..=budget queued frames, or NothingToSend",
        fields { budget: u8 ["frames", "maximum number of frames the board may send (1..=8)"] }
    }
    /// The polled board has nothing (more) to send.
    0x02 NothingToSend {
        from: BOARDS,
        to: IA,
        answer: "none",
        fields { }
    }
    /// Positive acknowledgement of an order addressed to one board.
    0x03 Ack {
        from: BOARDS,
        to: IA,
        answer: "none",
        fields { instruction: u8 ["", "code of the acknowledged instruction"] }
    }
    /// Negative acknowledgement: the order was understood as a frame but refused.
    0x04 Nack {
        from: BOARDS,
        to: IA,
        answer: "none",
        fields {
            instruction: u8 ["", "code of the refused instruction"],
            error: NackCode ["", "why it was refused"],
        }
    }
    /// `Deplacement_Servo`: move several servos, on any number of boards, so that they all
    /// arrive together after `time_ms`. Each MF board moves the servos whose `id / 10` is its
    /// address (local `id % 10`: 0-5 PWM, 6-9 AX-12, for which it computes the moving speed from
    /// the distance and the time). Layout exactly as the seed: count, time, then the entries.
    0x10 MoveServos {
        from: IA,
        to: MF.or(BROADCAST),
        answer: "none when broadcast; Ack or Nack when addressed to one board",
        custom { }
    }
    /// State of one servo, queued by its MF board when an AX-12 fails (no answer, bad
    /// checksum, error bits) or recovers, and sent at the next Poll.
    0x11 ServoStatus {
        from: MF,
        to: IA,
        answer: "none",
        fields {
            servo: GlobalServoId ["", "global servo ID"],
            fault: ServoFault ["", "fault kind"],
            device_error: u8 ["", "Dynamixel status error bits (b0 voltage, b1 angle, b2 overheat, b3 range, b4 checksum, b5 overload, b6 instruction), 0 if none"],
            position: u16 ["AX-12 units", "last known present position (0..=1023), 0 if unknown"],
        }
    }
    /// Drive to a point of the table (rotate toward it, then advance, curving slightly).
    0x20 Goto {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            x_mm: i16 ["mm", "target X in the table frame"],
            y_mm: i16 ["mm", "target Y in the table frame"],
        }
    }
    /// Rotate in place to an absolute heading.
    0x21 RotateTo {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields { theta_mrad: i16 ["mrad", "target heading, counter-clockwise from +X, -3142..=3142"] }
    }
    /// Stop now (decelerate at the configured limit and hold position).
    0x22 Stop {
        from: IA,
        to: MF.or(BROADCAST),
        answer: "none when broadcast; Ack or Nack when addressed to one board",
        fields { }
    }
    /// Speed limits of the trapezoidal profile.
    0x23 SetSpeedLimits {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            linear_mm_s: u16 ["mm/s", "maximum forward speed"],
            angular_mrad_s: u16 ["mrad/s", "maximum rotation speed"],
        }
    }
    /// Acceleration limits of the trapezoidal profile.
    0x24 SetAccelLimits {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            linear_mm_s2: u16 ["mm/s²", "maximum forward acceleration"],
            angular_mrad_s2: u16 ["mrad/s²", "maximum rotation acceleration"],
        }
    }
    /// Gains of one loop of the PID cascade.
    0x25 SetPidGains {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            pid: PidLoop ["", "which loop"],
            kp: i32 ["Q16.16", "proportional gain × 65536"],
            ki: i32 ["Q16.16", "integral gain × 65536"],
            kd: i32 ["Q16.16", "derivative gain × 65536"],
        }
    }
    /// Reset the odometry to a known pose (start position, wall calibration).
    0x26 SetPose {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            x_mm: i16 ["mm", "X in the table frame"],
            y_mm: i16 ["mm", "Y in the table frame"],
            theta_mrad: i16 ["mrad", "heading, counter-clockwise from +X"],
        }
    }
    /// Odometry pose, queued by the MF board at a regular interval and sent at the next Poll.
    0x27 PoseReport {
        from: MF,
        to: IA,
        answer: "none",
        fields {
            x_mm: i16 ["mm", "X in the table frame"],
            y_mm: i16 ["mm", "Y in the table frame"],
            theta_mrad: i16 ["mrad", "heading, counter-clockwise from +X"],
        }
    }
    /// Motion state change (queued on change, sent at the next Poll).
    0x28 MotionStatus {
        from: MF,
        to: IA,
        answer: "none",
        fields { state: MotionState ["", "motion state"] }
    }
    /// Drive straight along the current heading, holding it, by a signed distance (negative:
    /// backwards); refused (`Nack OutOfRange`) if the end point lies outside the table.
    0x29 MoveStraight {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields { distance_mm: i16 ["mm", "signed distance along the heading, negative = backwards"] }
    }
    /// Sensor inputs of an MF board.
    0x30 InputsReport {
        from: MF,
        to: IA,
        answer: "none",
        fields {
            contacts: u8 ["bits", "contact inputs, bit n = contact n (0..=5) closed; bits 6-7 are 0"],
            digital: u8 ["bits", "digital inputs, bit n = I/O n (0..=3) high; bits 4-7 are 0"],
            analog: [u16; 4] ["ADC counts", "analog inputs 0..=3, 12-bit (0..=4095 over 0..=3.3 V)"],
        }
    }
    /// Set outputs of an MF board: for every bit set in `mask`, output n takes the value of
    /// bit n of `values`.
    0x31 SetOutputs {
        from: IA,
        to: MF,
        answer: "Ack or Nack",
        fields {
            mask: u8 ["bits", "outputs to change: bits 0-3 digital I/O, bits 4-5 power outputs"],
            values: u8 ["bits", "new levels, same bit layout"],
        }
    }
    /// Battery and emergency-stop state, queued by the power board periodically and on change.
    0x40 BatteryReport {
        from: POWER,
        to: IA,
        answer: "none",
        fields {
            voltage_mv: u16 ["mV", "battery voltage (14000..=20000 nominal)"],
            estop: EstopState ["", "emergency stop button"],
            power_on: bool ["", "30 A power MOSFET on"],
        }
    }
    /// Switch the power MOSFET.
    0x41 SetPower {
        from: IA,
        to: POWER,
        answer: "Ack or Nack (Nack Busy while the emergency stop is pressed)",
        fields { on: bool ["", "true = power on"] }
    }
    /// The start jack was pulled: the match begins (boards start their match log).
    0x50 MatchStart {
        from: IA,
        to: BROADCAST,
        answer: "none",
        fields {
            color: TeamColor ["", "team colour"],
            duration_s: u8 ["s", "match duration (90)"],
        }
    }
    /// The match is over: every board stops its actuators and closes its match log.
    0x51 MatchEnd {
        from: IA,
        to: BROADCAST,
        answer: "none",
        fields { }
    }
    /// Ask a board for chunk `chunk` of its last match log (offset = chunk × 64).
    0x60 LogRequest {
        from: IA,
        to: BOARDS,
        answer: "LogChunk, or Nack OutOfRange past the end",
        fields { chunk: u16 ["", "chunk number"] }
    }
    /// One chunk of a board's match log.
    0x61 LogChunk {
        from: BOARDS,
        to: IA,
        answer: "none",
        custom { }
    }
}

wire_enum! {
    /// Why a board refused an order (`Nack`).
    pub enum NackCode {
        /// The instruction is not known to this firmware.
        UnknownInstruction = 1,
        /// The payload did not decode.
        Malformed = 2,
        /// A servo ID does not exist on this board.
        InvalidServo = 3,
        /// A value or chunk number is out of range.
        OutOfRange = 4,
        /// The board cannot do it now (e.g. emergency stop pressed).
        Busy = 5,
        /// The board understands the instruction but does not implement it.
        NotSupported = 6,
    }
}

wire_enum! {
    /// Kind of servo fault (`ServoStatus`).
    pub enum ServoFault {
        /// The servo works (sent on recovery).
        Ok = 0,
        /// The AX-12 did not answer.
        NoResponse = 1,
        /// The AX-12 answered with a bad checksum.
        BadChecksum = 2,
        /// The AX-12 reported error bits (see `device_error`).
        DeviceError = 3,
        /// The AX-12 answered with a malformed status packet.
        BadPacket = 4,
    }
}

wire_enum! {
    /// Loops of the PID cascade.
    pub enum PidLoop {
        /// Outer loop on distance.
        Distance = 0,
        /// Outer loop on rotation.
        Rotation = 1,
        /// Inner velocity loop, left motor.
        LeftSpeed = 2,
        /// Inner velocity loop, right motor.
        RightSpeed = 3,
    }
}

wire_enum! {
    /// Motion state of an MF board.
    pub enum MotionState {
        /// No order.
        Idle = 0,
        /// Moving toward the target.
        Moving = 1,
        /// Target reached.
        Arrived = 2,
        /// Stalled (wheel slip or obstacle): the order is abandoned.
        Blocked = 3,
    }
}

wire_enum! {
    /// Emergency stop state.
    pub enum EstopState {
        /// Released: power may be on.
        Released = 0,
        /// Pressed: power is cut.
        Pressed = 1,
    }
}

wire_enum! {
    /// Team colour (the two colours of the year's rules).
    pub enum TeamColor {
        /// First colour of the rules (e.g. yellow).
        Primary = 0,
        /// Second colour of the rules (e.g. green).
        Secondary = 1,
    }
}

// ---------------------------------------------------------------------------------------------
// Custom payloads
// ---------------------------------------------------------------------------------------------

/// Maximum servos in one `MoveServos`: `(MAX_PAYLOAD - 3) / 5` = 23.
pub const MAX_MOVE_SERVOS: usize = (MAX_PAYLOAD - 3) / 5;

/// One entry of `MoveServos`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ServoMove {
    /// Global servo ID.
    pub id: GlobalServoId,
    /// Destination: AX-12 position units (0..=1023 over 300°) or, for a PWM servo, the
    /// board-specific set-point (pulse width in µs, or raw compare value).
    pub destination: u16,
    /// Maximum torque (AX-12 torque limit, 0..=1023; ignored by PWM servos).
    pub max_torque: u16,
}

/// `Deplacement_Servo`: see [`Instruction::MoveServos`].
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct MoveServos {
    /// Move duration in ms: all servos arrive together after this time.
    pub time_ms: u16,
    /// The servos to move.
    pub servos: Vec<ServoMove, MAX_MOVE_SERVOS>,
}

impl MoveServos {
    /// Builds the message from `(global id, destination, max torque)` triples, validating IDs.
    pub fn new(time_ms: u16, servos: &[(u8, u16, u16)]) -> Result<MoveServos, PayloadError> {
        let mut out = MoveServos {
            time_ms,
            servos: Vec::new(),
        };
        for &(id, destination, max_torque) in servos {
            let id = GlobalServoId::new(id).map_err(|_| PayloadError::InvalidValue {
                field: "id",
                value: id as u32,
            })?;
            out.servos
                .push(ServoMove {
                    id,
                    destination,
                    max_torque,
                })
                .map_err(|_| PayloadError::CountMismatch {
                    field: "count",
                    declared: servos.len(),
                    actual: MAX_MOVE_SERVOS,
                })?;
        }
        Ok(out)
    }

    /// The entries for the servos of board `board` (what an MF board acts on).
    pub fn for_board(&self, board: crate::Address) -> impl Iterator<Item = &ServoMove> + '_ {
        self.servos.iter().filter(move |s| s.id.board() == board)
    }
}

impl Payload for MoveServos {
    const INSTRUCTION: Instruction = Instruction::MoveServos;
    const LAYOUT: &'static [FieldInfo] = &[
        FieldInfo {
            name: "count",
            ty: "u8",
            size: 1,
            unit: "",
            doc: "number N of servo entries (0..=23)",
            repeated: false,
            values: &[],
        },
        FieldInfo {
            name: "time_ms",
            ty: "u16",
            size: 2,
            unit: "ms",
            doc: "move duration: all servos arrive together",
            repeated: false,
            values: &[],
        },
        FieldInfo {
            name: "id",
            ty: "GlobalServoId",
            size: 1,
            unit: "",
            doc: "global servo ID = board × 10 + local ID (10..=159)",
            repeated: true,
            values: &[],
        },
        FieldInfo {
            name: "destination",
            ty: "u16",
            size: 2,
            unit: "servo units",
            doc: "AX-12: goal position 0..=1023 (300°); PWM: board set-point",
            repeated: true,
            values: &[],
        },
        FieldInfo {
            name: "max_torque",
            ty: "u16",
            size: 2,
            unit: "AX-12 units",
            doc: "AX-12 torque limit 0..=1023 (ignored by PWM servos)",
            repeated: true,
            values: &[],
        },
    ];
    const MIN_LEN: usize = 3;
    const MAX_LEN: usize = 3 + 5 * MAX_MOVE_SERVOS;

    fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.u8(self.servos.len() as u8)?;
        w.u16(self.time_ms)?;
        for s in &self.servos {
            w.u8(s.id.raw())?;
            w.u16(s.destination)?;
            w.u16(s.max_torque)?;
        }
        Ok(())
    }

    fn decode(r: &mut Reader<'_>) -> Self {
        let mut m = MoveServos::default();
        Self::decode_into(r, &mut m);
        m
    }

    /// Fills `out` in place.
    fn decode_into(r: &mut Reader<'_>, out: &mut Self) {
        let count = u8::get(r, "count") as usize;
        out.time_ms = u16::get(r, "time_ms");
        let servos = &mut out.servos;
        servos.clear();
        if !r.failed() && (count > MAX_MOVE_SERVOS || r.remaining() != count * 5) {
            r.fail(PayloadError::CountMismatch {
                field: "count",
                declared: count,
                actual: r.remaining() / 5,
            });
        }
        if !r.failed() {
            for _ in 0..count {
                let s = ServoMove {
                    id: GlobalServoId::get(r, "id"),
                    destination: u16::get(r, "destination"),
                    max_torque: u16::get(r, "max_torque"),
                };
                // Cannot fail: count <= MAX_MOVE_SERVOS was checked above.
                let _ = servos.push(s);
            }
        }
    }
}

impl fmt::Display for MoveServos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "MoveServos {}ms [", self.time_ms)?;
        for (i, s) in self.servos.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{}→{} τ{}", s.id, s.destination, s.max_torque)?;
        }
        f.write_str("]")
    }
}

/// Data bytes per `LogChunk` (the last chunk may be shorter).
pub const LOG_CHUNK_SIZE: usize = 64;

/// One chunk of a match log: see [`Instruction::LogChunk`].
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct LogChunk {
    /// Chunk number (echo of the request).
    pub chunk: u16,
    /// Byte offset of `data` in the log (`chunk × 64`).
    pub offset: u32,
    /// Total length of the log in bytes.
    pub total_len: u32,
    /// The bytes (up to 64; the payload length gives the count).
    pub data: Vec<u8, LOG_CHUNK_SIZE>,
}

impl Payload for LogChunk {
    const INSTRUCTION: Instruction = Instruction::LogChunk;
    const LAYOUT: &'static [FieldInfo] = &[
        FieldInfo {
            name: "chunk",
            ty: "u16",
            size: 2,
            unit: "",
            doc: "chunk number (echo of the request)",
            repeated: false,
            values: &[],
        },
        FieldInfo {
            name: "offset",
            ty: "u32",
            size: 4,
            unit: "bytes",
            doc: "offset of the data in the log (chunk × 64)",
            repeated: false,
            values: &[],
        },
        FieldInfo {
            name: "total_len",
            ty: "u32",
            size: 4,
            unit: "bytes",
            doc: "total length of the log",
            repeated: false,
            values: &[],
        },
        FieldInfo {
            name: "data",
            ty: "u8",
            size: 1,
            unit: "",
            doc: "log bytes, 0..=64 (count = payload length - 10)",
            repeated: true,
            values: &[],
        },
    ];
    const MIN_LEN: usize = 10;
    const MAX_LEN: usize = 10 + LOG_CHUNK_SIZE;

    fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.u16(self.chunk)?;
        w.bytes(&self.offset.to_le_bytes())?;
        w.bytes(&self.total_len.to_le_bytes())?;
        w.bytes(&self.data)
    }

    fn decode(r: &mut Reader<'_>) -> Self {
        let mut c = LogChunk::default();
        Self::decode_into(r, &mut c);
        c
    }

    /// Fills `out` in place.
    fn decode_into(r: &mut Reader<'_>, out: &mut Self) {
        out.chunk = u16::get(r, "chunk");
        out.offset = u32::get(r, "offset");
        out.total_len = u32::get(r, "total_len");
        out.data.clear();
        let rest = r.rest();
        if out.data.extend_from_slice(rest).is_err() {
            r.fail(PayloadError::CountMismatch {
                field: "data",
                declared: rest.len(),
                actual: LOG_CHUNK_SIZE,
            });
        }
    }
}

impl fmt::Display for LogChunk {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "LogChunk chunk={} offset={} total_len={} data=",
            self.chunk, self.offset, self.total_len
        )?;
        for b in &self.data {
            write!(f, "{b:02x}")?;
        }
        write!(f, " ({} bytes)", self.data.len())
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Message {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

// ---------------------------------------------------------------------------------------------
// proptest generators
// ---------------------------------------------------------------------------------------------
#[cfg(test)]
mod arb {
    use super::*;
    use proptest::prelude::*;

    macro_rules! arb_any {
        ($($t:ty),*) => {$(
            impl Arb for $t {
                fn arb() -> BoxedStrategy<Self> { any::<$t>().boxed() }
            }
        )*};
    }
    arb_any!(u8, i8, u16, i16, u32, i32, bool, [u16; 4]);

    macro_rules! arb_enum {
        ($($t:ty),*) => {$(
            impl Arb for $t {
                fn arb() -> BoxedStrategy<Self> {
                    proptest::sample::select(<$t>::VALUES)
                        .prop_map(|(c, _, _)| <$t>::from_code(c).unwrap())
                        .boxed()
                }
            }
        )*};
    }
    arb_enum!(
        NackCode,
        ServoFault,
        PidLoop,
        MotionState,
        EstopState,
        TeamColor
    );

    impl Arb for GlobalServoId {
        fn arb() -> BoxedStrategy<Self> {
            (GlobalServoId::MIN..=GlobalServoId::MAX)
                .prop_map(|v| GlobalServoId::new(v).unwrap())
                .boxed()
        }
    }

    impl Arb for MoveServos {
        fn arb() -> BoxedStrategy<Self> {
            (
                any::<u16>(),
                proptest::collection::vec(
                    (GlobalServoId::arb(), any::<u16>(), any::<u16>()),
                    0..=MAX_MOVE_SERVOS,
                ),
            )
                .prop_map(|(time_ms, v)| MoveServos {
                    time_ms,
                    servos: v
                        .into_iter()
                        .map(|(id, destination, max_torque)| ServoMove {
                            id,
                            destination,
                            max_torque,
                        })
                        .collect(),
                })
                .boxed()
        }
    }

    impl Arb for LogChunk {
        fn arb() -> BoxedStrategy<Self> {
            (
                any::<u16>(),
                any::<u32>(),
                any::<u32>(),
                proptest::collection::vec(any::<u8>(), 0..=LOG_CHUNK_SIZE),
            )
                .prop_map(|(chunk, offset, total_len, data)| LogChunk {
                    chunk,
                    offset,
                    total_len,
                    data: Vec::from_slice(&data).unwrap(),
                })
                .boxed()
        }
    }
}
