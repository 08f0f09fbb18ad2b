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
    /// Past the end of `buf`, count instead of failing (see [`counting`](Self::counting)).
    counting: bool,
}

impl<'a> Writer<'a> {
    /// Writes into `buf` (its length is the capacity).
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer {
            buf,
            pos: 0,
            counting: false,
        }
    }

    /// Writes into `buf` as far as it goes, then only counts: [`len`](Self::len) is then the
    /// whole payload's length (what a caller whose buffer is too small needs to know), and
    /// the bytes past the first one that did not fit are not written.
    pub(crate) fn counting(buf: &'a mut [u8]) -> Self {
        Writer {
            buf,
            pos: 0,
            counting: true,
        }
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
            None if self.counting => {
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
///
/// The first error is kept (as `?` after every field would) and ends the reading: later reads
/// return placeholders and record nothing; [`finish`](Self::finish) reports it. A payload
/// decoder is then straight-line code, one call per field, with one error exit at the end:
/// the boards carry a few bytes per field instead of an error path per field.
pub struct Reader<'a> {
    data: &'a [u8],
    error: Option<PayloadError>,
}

impl<'a> Reader<'a> {
    /// Reads from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Reader { data, error: None }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len()
    }

    /// `true` once an error is recorded.
    pub fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// Records `e`, unless an earlier error is recorded.
    pub fn fail(&mut self, e: PayloadError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
    }

    /// A little-endian unsigned integer of `n` bytes (at most 4); 0 if it is missing (then
    /// [`PayloadError::TooShort`] is recorded) or after an error.
    // Boards: one shared copy, called once per field. Hosts: inlined (speed).
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub fn uint(&mut self, n: usize, field: &'static str) -> u32 {
        if self.error.is_some() {
            return 0;
        }
        if n > self.data.len() {
            self.fail(PayloadError::TooShort { field });
            return 0;
        }
        let (head, tail) = self.data.split_at(n);
        self.data = tail;
        head.iter().rev().fold(0, |v, &b| v << 8 | u32::from(b))
    }

    /// One byte that must lie in `lo..=hi` ([`PayloadError::InvalidValue`] otherwise); `lo` if
    /// it is missing or invalid, or after an error.
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub fn byte_in(&mut self, field: &'static str, lo: u8, hi: u8) -> u8 {
        let v = self.uint(1, field) as u8;
        if self.error.is_none() && (lo..=hi).contains(&v) {
            return v;
        }
        self.fail(PayloadError::InvalidValue {
            field,
            value: v.into(),
        });
        lo
    }

    /// Takes everything left.
    pub fn rest(&mut self) -> &'a [u8] {
        let r = self.data;
        self.data = &[];
        r
    }

    /// The recorded error, or [`PayloadError::TrailingBytes`] if bytes are left.
    pub fn finish(&self) -> Result<(), PayloadError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        if self.data.is_empty() {
            Ok(())
        } else {
            Err(PayloadError::TrailingBytes {
                extra: self.data.len(),
            })
        }
    }
}

/// Most values a fixed payload layout holds (an array counts its elements).
pub const MAX_VALUES: usize = 8;

/// The raw values of a fixed payload layout, in wire order (see [`Reader::fields`]).
pub type Values = [u32; MAX_VALUES];

/// How a field type reads: `count` values of `size` bytes; a one-byte value must lie in
/// `lo..=hi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Bytes per value (1, 2 or 4).
    pub size: u8,
    /// Lowest valid value (one-byte values).
    pub lo: u8,
    /// Highest valid value (one-byte values).
    pub hi: u8,
    /// Number of values (arrays).
    pub count: u8,
}

impl Shape {
    /// One value of `size` bytes, any value valid.
    pub const fn int(size: usize) -> Shape {
        Shape {
            size: size as u8,
            lo: 0,
            hi: 0xFF,
            count: 1,
        }
    }

    /// One byte in `lo..=hi`.
    pub const fn byte_in(lo: u8, hi: u8) -> Shape {
        Shape {
            size: 1,
            lo,
            hi,
            count: 1,
        }
    }
}

/// One field of a fixed payload layout, as the table-driven decoder reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldShape {
    /// Field name (for errors).
    pub name: &'static str,
    /// Its shape.
    pub shape: Shape,
}

/// Number of values a layout holds.
pub const fn values_in(fields: &[FieldShape]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < fields.len() {
        n += fields[i].shape.count as usize;
        i += 1;
    }
    n
}

/// Total number of fields of `layouts`.
pub(crate) const fn total_len(layouts: &[&[FieldShape]]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < layouts.len() {
        n += layouts[i].len();
        i += 1;
    }
    n
}

/// Same name and shape.
const fn same_field(a: &FieldShape, b: &FieldShape) -> bool {
    let (x, y) = (a.name.as_bytes(), b.name.as_bytes());
    if x.len() != y.len()
        || a.shape.size != b.shape.size
        || a.shape.lo != b.shape.lo
        || a.shape.hi != b.shape.hi
        || a.shape.count != b.shape.count
    {
        return false;
    }
    let mut i = 0;
    while i < x.len() {
        if x[i] != y[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// `layouts` in one table, a layout that already appears in it (a repeat, or a run of a
/// longer one) stored once: `(table, (start, len) of each layout, fields used)`. `T` is the
/// total without sharing ([`total_len`]), `N` the number of layouts.
pub(crate) const fn pack<const T: usize, const N: usize>(
    layouts: &[&[FieldShape]],
) -> ([FieldShape; T], [(u8, u8); N], usize) {
    assert!(
        layouts.len() == N && T <= u8::MAX as usize,
        "spans are bytes"
    );
    let mut table = [FieldShape {
        name: "",
        shape: Shape::int(1),
    }; T];
    let mut spans = [(0u8, 0u8); N];
    let mut used = 0;
    let mut i = 0;
    while i < N {
        let layout = layouts[i];
        let len = layout.len();
        // The first run of `table[..used]` equal to `layout`, if any.
        let mut found = used;
        let mut start = 0;
        while len > 0 && start + len <= used {
            let mut j = 0;
            while j < len && same_field(&table[start + j], &layout[j]) {
                j += 1;
            }
            if j == len {
                found = start;
                break;
            }
            start += 1;
        }
        if found == used {
            let mut j = 0;
            while j < len {
                table[used + j] = layout[j];
                j += 1;
            }
            used += len;
        }
        spans[i] = (found as u8, len as u8);
        i += 1;
    }
    (table, spans, used)
}

/// One field of the boards' layout table ([`Layout`]), 6 bytes instead of a [`FieldShape`]'s
/// 12: its name as a range of the table's name bytes, its shape in four bytes (size and count
/// share one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PackedField {
    /// Offset of the name in [`Layout::names`].
    name_at: u16,
    /// Length of the name.
    name_len: u8,
    /// Bytes per value (low nibble) and number of values (high nibble).
    size_count: u8,
    /// Lowest valid value (one-byte values).
    lo: u8,
    /// Highest valid value (one-byte values).
    hi: u8,
}

impl PackedField {
    /// The field's shape.
    #[inline(always)]
    pub const fn shape(&self) -> Shape {
        Shape {
            size: self.size_count & 0x0F,
            lo: self.lo,
            hi: self.hi,
            count: self.size_count >> 4,
        }
    }

    /// The field's name, from the name bytes of its table (`""` if `names` is not its table's).
    #[inline(always)]
    pub fn name(&self, names: &'static str) -> &'static str {
        let at = usize::from(self.name_at);
        names.get(at..at + usize::from(self.name_len)).unwrap_or("")
    }
}

/// A fixed payload layout as the table-driven decoder reads it ([`Reader::fields`]): its
/// fields, packed, and the name bytes of their table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// The fields, in wire order.
    pub fields: &'static [PackedField],
    /// Every name of the table the fields come from.
    pub names: &'static str,
}

impl Layout {
    /// The fields, unpacked (tools and tests).
    pub fn iter(&self) -> impl Iterator<Item = FieldShape> + '_ {
        self.fields.iter().map(|f| FieldShape {
            name: f.name(self.names),
            shape: f.shape(),
        })
    }
}

/// Where `needle` first occurs in `hay[..used]`, or `used`.
const fn find(hay: &[u8], used: usize, needle: &[u8]) -> usize {
    let mut start = 0;
    while start + needle.len() <= used {
        let mut j = 0;
        while j < needle.len() && hay[start + j] == needle[j] {
            j += 1;
        }
        if j == needle.len() {
            return start;
        }
        start += 1;
    }
    used
}

/// Total length of the names of `table[..n]`: room for their bytes ([`pack_names`]).
pub(crate) const fn names_len(table: &[FieldShape], n: usize) -> usize {
    let mut len = 0;
    let mut i = 0;
    while i < n {
        len += table[i].name.len();
        i += 1;
    }
    len
}

/// The names of `table[..n]` in one byte string, a name that already occurs in it (whole or
/// inside a longer one) stored once: `(bytes, bytes used)`. `B` is [`names_len`].
pub(crate) const fn pack_names<const B: usize>(table: &[FieldShape], n: usize) -> ([u8; B], usize) {
    let mut out = [0u8; B];
    let mut used = 0;
    let mut i = 0;
    while i < n {
        let name = table[i].name.as_bytes();
        if find(&out, used, name) == used {
            let mut j = 0;
            while j < name.len() {
                out[used + j] = name[j];
                j += 1;
            }
            used += name.len();
        }
        i += 1;
    }
    (out, used)
}

/// The first `N` bytes of `bytes`.
pub(crate) const fn prefix_bytes<const N: usize, const B: usize>(bytes: &[u8; B]) -> [u8; N] {
    let mut out = [0u8; N];
    let mut i = 0;
    while i < N {
        out[i] = bytes[i];
        i += 1;
    }
    out
}

/// The name bytes as a string (they are the names' own bytes, whole names: valid UTF-8).
pub(crate) const fn names_str(bytes: &[u8]) -> &str {
    match core::str::from_utf8(bytes) {
        Ok(s) => s,
        Err(_) => panic!("field names are UTF-8"),
    }
}

/// `table[..N]` packed, each name found in `names` ([`pack_names`]).
pub(crate) const fn pack_fields<const N: usize>(
    table: &[FieldShape],
    names: &[u8],
) -> [PackedField; N] {
    let mut out = [PackedField {
        name_at: 0,
        name_len: 0,
        size_count: 0,
        lo: 0,
        hi: 0,
    }; N];
    let mut i = 0;
    while i < N {
        let f = table[i];
        let name = f.name.as_bytes();
        let at = find(names, names.len(), name);
        let Shape {
            size,
            lo,
            hi,
            count,
        } = f.shape;
        assert!(
            at < names.len() || name.is_empty(),
            "every name is in the name bytes"
        );
        assert!(
            at <= u16::MAX as usize && name.len() <= u8::MAX as usize,
            "a name's place fits its bytes"
        );
        assert!(size < 16 && count < 16, "size and count fit a nibble each");
        out[i] = PackedField {
            name_at: at as u16,
            name_len: name.len() as u8,
            size_count: size | count << 4,
            lo,
            hi,
        };
        i += 1;
    }
    out
}

/// The value at `*k` of `v`, then `*k` moves on (a field's placeholder is 0).
#[inline(always)]
pub fn take_value(v: &Values, k: &mut usize) -> u32 {
    let x = v.get(*k).copied().unwrap_or(0);
    *k += 1;
    x
}

impl Reader<'_> {
    /// Reads the values of a fixed layout, in order, with the errors `?` after every field
    /// would give (see [`Reader`]); a typed payload is then built from them without error
    /// paths. One copy on the boards for every instruction.
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub fn fields(&mut self, layout: Layout) -> Values {
        let mut v = [0; MAX_VALUES];
        let mut k = 0;
        for f in layout.fields {
            let Shape {
                size,
                lo,
                hi,
                count,
            } = f.shape();
            let name = f.name(layout.names);
            for _ in 0..count {
                let x = if size == 1 {
                    self.byte_in(name, lo, hi).into()
                } else {
                    self.uint(size.into(), name)
                };
                if let Some(slot) = v.get_mut(k) {
                    *slot = x;
                }
                k += 1;
            }
        }
        v
    }
}

/// The code range `(lowest, highest)` of an enum's `VALUES`, which must be contiguous (then a
/// range check validates a code).
pub(crate) const fn code_range(values: &[(u8, &str, &str)]) -> (u8, u8) {
    assert!(!values.is_empty(), "an enum needs a value");
    let (mut lo, mut hi) = (values[0].0, values[0].0);
    let mut i = 1;
    while i < values.len() {
        let c = values[i].0;
        if c < lo {
            lo = c;
        }
        if c > hi {
            hi = c;
        }
        i += 1;
    }
    // The codes are distinct (enum discriminants): as many as the range holds = contiguous.
    assert!(
        (hi - lo) as usize + 1 == values.len(),
        "wire enum codes must be contiguous"
    );
    (lo, hi)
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
    /// Reads the value; `field` names it in errors. On an error (recorded in `r`, see
    /// [`Reader`]) the value is a placeholder.
    fn get(r: &mut Reader<'_>, field: &'static str) -> Self;
    /// How [`Reader::fields`] reads it.
    const SHAPE: Shape;
    /// The value from the raw values of [`Reader::fields`], from `v[*k]` on (then `*k` moves
    /// past it); the values are valid for [`SHAPE`](Self::SHAPE).
    fn from_values(v: &Values, k: &mut usize) -> Self;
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
            fn get(r: &mut Reader<'_>, field: &'static str) -> Self {
                // Truncates to the type's width, two's complement for the signed ones.
                r.uint(Self::SIZE, field) as $t
            }
            const SHAPE: Shape = Shape::int(Self::SIZE);
            #[inline(always)]
            fn from_values(v: &Values, k: &mut usize) -> Self {
                take_value(v, k) as $t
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
    fn get(r: &mut Reader<'_>, field: &'static str) -> Self {
        r.byte_in(field, 0, 1) != 0
    }
    const SHAPE: Shape = Shape::byte_in(0, 1);
    #[inline(always)]
    fn from_values(v: &Values, k: &mut usize) -> Self {
        take_value(v, k) != 0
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
    fn get(r: &mut Reader<'_>, field: &'static str) -> Self {
        use crate::GlobalServoId as Id;
        Id(r.byte_in(field, Id::MIN, Id::MAX))
    }
    const SHAPE: Shape = Shape::byte_in(crate::GlobalServoId::MIN, crate::GlobalServoId::MAX);
    #[inline(always)]
    fn from_values(v: &Values, k: &mut usize) -> Self {
        crate::GlobalServoId(take_value(v, k) as u8)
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

            /// Lowest and highest code (the codes are contiguous: checked at compile time).
            const CODE_RANGE: (u8, u8) = $crate::wire::code_range(Self::VALUES);

            /// The value of the lowest code (a decoder's placeholder).
            const LOWEST: Self = match Self::from_code(Self::CODE_RANGE.0) {
                Some(v) => v,
                None => panic!("no value at the lowest code"),
            };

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
            fn get(r: &mut $crate::wire::Reader<'_>, field: &'static str) -> Self {
                let (lo, hi) = Self::CODE_RANGE;
                match Self::from_code(r.byte_in(field, lo, hi)) {
                    Some(v) => v,
                    None => Self::LOWEST,
                }
            }
            const SHAPE: $crate::wire::Shape =
                $crate::wire::Shape::byte_in(Self::CODE_RANGE.0, Self::CODE_RANGE.1);
            #[inline(always)]
            fn from_values(v: &$crate::wire::Values, k: &mut usize) -> Self {
                match Self::from_code($crate::wire::take_value(v, k) as u8) {
                    Some(v) => v,
                    None => Self::LOWEST,
                }
            }
        }
    };
}
pub(crate) use wire_enum;
