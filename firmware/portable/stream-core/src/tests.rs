//! The core on a toy framing: `7E 5v LEN body… SUM`, version 1 only, SUM = Σ body.

use std::vec::Vec;

use crate::*;

struct Toy;

impl Framing for Toy {
    type Error = FramingError;
    const SYNC0: u8 = 0x7E;
    const HEADER_LEN: usize = 3;
    const LEN_MIN: u8 = 1;
    const LEN_MAX: u8 = 6;
    const LEN_EXTRA: usize = 4;
    const PARTIAL_WAIT: usize = 2;
    fn sync(data: &[u8]) -> Sync {
        match data.get(1) {
            None => Sync::Partial,
            Some(b) if b & 0xF0 != 0x50 => Sync::Invalid,
            Some(0x51) => Sync::Valid,
            Some(b) => Sync::Version(b & 0x0F),
        }
    }
    fn resync_point(pair: [u8; 2]) -> bool {
        pair == [0x7E, 0x51]
    }
    fn verify(frame: &[u8]) -> Result<(), (u32, u32)> {
        let (content, sum) = frame.split_at(frame.len() - 1);
        let computed = content[3..].iter().fold(0u8, |a, &b| a.wrapping_add(b));
        if computed == sum[0] {
            Ok(())
        } else {
            Err((computed.into(), sum[0].into()))
        }
    }
}

fn toy(body: &[u8]) -> Vec<u8> {
    let mut v = std::vec![0x7E, 0x51, body.len() as u8];
    v.extend_from_slice(body);
    v.push(body.iter().fold(0u8, |a, &b| a.wrapping_add(b)));
    v
}

type Dec = StreamDecoder<Toy, { Toy::MAX_FRAME }>;

type Got = Result<(Vec<u8>, Span), FramingError>;

fn all(d: &mut Dec, bytes: &[u8]) -> Vec<Got> {
    let mut out = Vec::new();
    d.feed_all(bytes, |e| {
        out.push(e.map(|f| (f.body().to_vec(), f.span())))
    });
    out
}

#[test]
fn frames_spans_and_stats() {
    let mut input = std::vec![1, 2, 0x7E, 0x40];
    input.extend(toy(&[9, 8]));
    input.extend(toy(&[1, 2, 3, 4, 5, 6]));
    let mut d = Dec::new();
    let ev = all(&mut d, &input);
    assert_eq!(
        ev,
        std::vec![
            Ok((std::vec![9, 8, 17], Span { start: 4, len: 6 })),
            Ok((std::vec![1, 2, 3, 4, 5, 6, 21], Span { start: 10, len: 10 })),
        ]
    );
    assert_eq!(
        d.stats(),
        Stats {
            frames: 2,
            errors: 0,
            skipped: 4
        }
    );
    assert_eq!(d.stream_offset(), input.len() as u64);
    assert!(d.buffered().is_empty());
}

#[test]
fn errors_then_rescan() {
    let good = toy(&[5]);
    let mut d = Dec::new();
    // Length byte out of range, unsupported version, bad sum, frame cut by a new one.
    let mut input = std::vec![0x7E, 0x51, 7];
    input.extend([0x7E, 0x52]);
    let mut bad = toy(&[1, 2]);
    *bad.last_mut().unwrap() ^= 1;
    input.extend(&bad);
    input.extend(&toy(&[1, 2, 3])[..4]);
    input.extend(&good);
    let ev = all(&mut d, &input);
    assert_eq!(
        ev,
        std::vec![
            Err(FramingError::Length { len: 7 }),
            Err(FramingError::Version { version: 2 }),
            Err(FramingError::Checksum {
                computed: 3,
                received: 2
            }),
            Err(FramingError::Truncated {
                expected: Some(7),
                got: 4
            }),
            Ok((std::vec![5, 5], Span { start: 15, len: 5 })),
        ]
    );
    assert_eq!(d.stats().errors, 4);
}

#[test]
fn idle_truncates_and_drops_lone_sync() {
    let mut d = Dec::new();
    assert_eq!(
        all(&mut d, &toy(&[1, 2])[..4]),
        std::vec![Err(FramingError::Truncated {
            expected: Some(6),
            got: 4
        })]
    );
    assert_eq!(d.last_span(), Span { start: 0, len: 4 });
    assert_eq!(
        all(&mut d, &[0x7E, 0x51]),
        std::vec![Err(FramingError::Truncated {
            expected: None,
            got: 2
        })]
    );
    assert_eq!(all(&mut d, &[0x7E]), std::vec![]);
    assert_eq!(d.stats().errors, 2);
    assert!(d.buffered().is_empty());
}

/// Frames found by a rescan deep inside the buffer make the live bytes wander towards its
/// end; the decoder compacts them and loses nothing, whatever the alignment.
#[test]
fn rescans_at_every_offset_lose_nothing() {
    for pad in 0..Toy::MAX_FRAME {
        let mut input = std::vec![0x7E, 0x51, 6];
        input.extend(std::iter::repeat_n(0x33, pad.min(6)));
        for i in 0..40u8 {
            input.extend(toy(&[i, i]));
        }
        let mut d = Dec::new();
        let ev = all(&mut d, &input);
        let ok: Vec<u8> = ev
            .iter()
            .filter_map(|e| e.as_ref().ok().map(|(b, _)| b[0]))
            .collect();
        assert_eq!(ok, (0..40).collect::<Vec<u8>>(), "pad {pad}: {ev:?}");
    }
}

#[test]
fn events_own_their_items() {
    let mut input = toy(&[1]);
    input.extend(toy(&[2]));
    let mut d = Dec::new();
    let got: Vec<_> = d.events(&input, |f| Ok(f.body()[0])).collect();
    assert_eq!(got, std::vec![Ok(1), Ok(2)]);
    let mut d = Dec::new();
    let mut n = 0;
    for &b in &input {
        if let Some(Ok(f)) = d.push(b) {
            // Borrowed from the decoder's buffer, valid until the next call.
            assert_eq!(f.bytes().len(), 5);
            n += 1;
        }
    }
    assert_eq!(n, 2);
}
