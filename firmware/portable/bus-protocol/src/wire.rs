//! Little-endian payload reader/writer and the [`Field`] trait that maps Rust field types to
//! their wire representation. All multi-byte integers on the bus are little-endian.

use core::fmt;

/// Why a payload could not be turned into a typed message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PayloadError {
    /// The payload ended before field `field` was complete.
    TooShort {
        /// Name of the field being read.
        field: &'static str,
    },
    /// Bytes are left after the last field.
    TrailingBytes {
        /// How many bytes were left.
        extra: usize,
    },
    /// A field holds a value outside its domain (unknown enum value, reserved bit set, invalid
    /// servo ID, non-0/1 boolean).
    InvalidValue {
        /// Name of the field.
        field: &'static str,
        /// The offending raw value.
        value: u32,
    },
    /// A count field disagrees with the number of entries actually present, or exceeds the
    /// maximum.
    CountMismatch {
        /// Name of the count field.
        field: &'static str,
        /// Declared count.
        declared: usize,
        /// What the payload length implies (or the maximum allowed).
        actual: usize,
    },
}

impl fmt::Display for PayloadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PayloadError::TooShort { field } => {
                write!(f, "payload too short: missing field `{field}`")
            }
            PayloadError::TrailingBytes { extra } => {
                write!(f, "payload too long: {extra} unexpected trailing byte(s)")
            }
            PayloadError::InvalidValue { field, value } => {
                write!(f, "invalid value {value} (0x{value:X}) in field `{field}`")
            }
            PayloadError::CountMismatch {
                field,
                declared,
                actual,
            } => write!(
                f,
                "count mismatch: `{field}` declares {declared} but the payload holds {actual}"
            ),
        }
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for PayloadError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// Why a frame could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer cannot hold the frame.
    BufferTooSmall {
        /// Bytes needed (at least).
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// The payload exceeds [`MAX_PAYLOAD`](crate::MAX_PAYLOAD).
    PayloadTooLong {
        /// Payload length.
        len: usize,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferTooSmall { needed, available } => write!(
                f,
                "output buffer too small: frame needs {needed} bytes, {available} available"
            ),
            EncodeError::PayloadTooLong { len } => write!(
                f,
                "payload of {len} bytes exceeds the maximum of {}",
                crate::MAX_PAYLOAD
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

#[cfg(feature = "defmt")]
impl defmt::Format for EncodeError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// Appends payload bytes to a caller buffer, bounded by [`MAX_PAYLOAD`](crate::MAX_PAYLOAD).
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    /// Writes into `buf` (its length is the capacity).
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer { buf, pos: 0 }
    }

    /// Bytes written so far.
    pub fn len(&self) -> usize {
        self.pos
    }

    /// `true` if nothing was written.
    pub fn is_empty(&self) -> bool {
        self.pos == 0
    }

    /// Appends raw bytes.
    pub fn bytes(&mut self, data: &[u8]) -> Result<(), EncodeError> {
        let end = self.pos + data.len();
        if end > crate::MAX_PAYLOAD {
            return Err(EncodeError::PayloadTooLong { len: end });
        }
        let available = self.buf.len();
        match self.buf.get_mut(self.pos..end) {
            Some(dst) => {
                for (d, s) in dst.iter_mut().zip(data) {
                    *d = *s;
                }
                self.pos = end;
                Ok(())
            }
            None => Err(EncodeError::BufferTooSmall {
                needed: end,
                available,
            }),
        }
    }

    /// Appends one byte.
    pub fn u8(&mut self, v: u8) -> Result<(), EncodeError> {
        self.bytes(&[v])
    }

    /// Appends a little-endian u16.
    pub fn u16(&mut self, v: u16) -> Result<(), EncodeError> {
        self.bytes(&v.to_le_bytes())
    }
}

/// Reads payload fields, never past the end.
pub struct Reader<'a> {
    data: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Reader { data }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len()
    }

    /// Takes `n` bytes.
    pub fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], PayloadError> {
        if n > self.data.len() {
            return Err(PayloadError::TooShort { field });
        }
        let (head, tail) = self.data.split_at(n);
        self.data = tail;
        Ok(head)
    }

    /// Takes exactly `N` bytes as an array.
    pub fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], PayloadError> {
        let s = self.take(N, field)?;
        s.try_into().map_err(|_| PayloadError::TooShort { field })
    }

    /// Takes everything left.
    pub fn rest(&mut self) -> &'a [u8] {
        let r = self.data;
        self.data = &[];
        r
    }

    /// Fails if bytes are left.
    pub fn finish(&self) -> Result<(), PayloadError> {
        if self.data.is_empty() {
            Ok(())
        } else {
            Err(PayloadError::TrailingBytes {
                extra: self.data.len(),
            })
        }
    }
}

/// A fixed-size value with a wire representation. Implemented for the integer types, `bool`
/// (one byte, 0 or 1), [`GlobalServoId`](crate::GlobalServoId) and the protocol's enums.
pub trait Field: Sized {
    /// Encoded size in bytes.
    const SIZE: usize;
    /// Type name used in the specification (`u8`, `i16`, `enum MotionState (u8)`, ...).
    const WIRE_TYPE: &'static str;
    /// For enums: `(code, name, description)` of every value.
    const VALUES: &'static [(u8, &'static str, &'static str)] = &[];
    /// Appends the value.
    fn put(&self, w: &mut Writer<'_>) -> Result<(), EncodeError>;
    /// Formats the value in a trace line.
    fn fmt_trace(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result;
    /// Reads the value; `field` names it in errors.
    fn get(r: &mut Reader<'_>, field: &'static str) -> Result<Self, PayloadError>;
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            const SIZE: usize = core::mem::size_of::<$t>();
            const WIRE_TYPE: &'static str = stringify!($t);
            fn put(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
                w.bytes(&self.to_le_bytes())
            }
            fn fmt_trace(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                fmt::Display::fmt(self, f)
            }
            fn get(r: &mut Reader<'_>, field: &'static str) -> Result<Self, PayloadError> {
                Ok(<$t>::from_le_bytes(r.array(field)?))
            }
        }
    )*};
}
int_field!(u8, i8, u16, i16, u32, i32);

impl Field for bool {
    const SIZE: usize = 1;
    const WIRE_TYPE: &'static str = "bool (u8: 0 or 1)";
    fn put(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.u8(*self as u8)
    }
    fn fmt_trace(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
    fn get(r: &mut Reader<'_>, field: &'static str) -> Result<Self, PayloadError> {
        match u8::get(r, field)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(PayloadError::InvalidValue {
                field,
                value: v as u32,
            }),
        }
    }
}

impl Field for crate::GlobalServoId {
    const SIZE: usize = 1;
    const WIRE_TYPE: &'static str = "u8 global servo ID";
    fn put(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.u8(self.raw())
    }
    fn fmt_trace(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
    fn get(r: &mut Reader<'_>, field: &'static str) -> Result<Self, PayloadError> {
        let v = u8::get(r, field)?;
        crate::GlobalServoId::new(v).map_err(|_| PayloadError::InvalidValue {
            field,
            value: v as u32,
        })
    }
}

/// Declares a `u8`-coded enum usable as a [`Field`], with `Display`, `TryFrom<u8>` and the list
/// of its values (for the specification).
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident { $( $(#[doc = $vdoc:literal])* $variant:ident = $code:literal ),* $(,)? }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[repr(u8)]
        pub enum $name { $( $(#[doc = $vdoc])* $variant = $code ),* }

        impl $name {
            /// Every value with its wire code and description, in code order.
            pub const VALUES: &'static [(u8, &'static str, &'static str)] =
                &[ $( ($code, stringify!($variant), concat!($($vdoc),*)) ),* ];

            /// Decodes a wire code.
            pub const fn from_code(code: u8) -> Option<Self> {
                match code { $( $code => Some($name::$variant), )* _ => None }
            }

            /// The wire code.
            pub const fn code(self) -> u8 { self as u8 }

            /// The variant name.
            pub const fn name(self) -> &'static str {
                match self { $( $name::$variant => stringify!($variant), )* }
            }
        }

        impl TryFrom<u8> for $name {
            type Error = u8;
            fn try_from(v: u8) -> Result<Self, u8> { Self::from_code(v).ok_or(v) }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl $crate::wire::Field for $name {
            const SIZE: usize = 1;
            const WIRE_TYPE: &'static str = concat!("u8 enum ", stringify!($name));
            const VALUES: &'static [(u8, &'static str, &'static str)] = <$name>::VALUES;
            fn put(&self, w: &mut $crate::wire::Writer<'_>) -> Result<(), $crate::wire::EncodeError> {
                w.u8(*self as u8)
            }
            fn fmt_trace(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
            fn get(r: &mut $crate::wire::Reader<'_>, field: &'static str)
                -> Result<Self, $crate::wire::PayloadError>
            {
                let v = <u8 as $crate::wire::Field>::get(r, field)?;
                Self::from_code(v).ok_or($crate::wire::PayloadError::InvalidValue { field, value: v as u32 })
            }
        }
    };
}
pub(crate) use wire_enum;
