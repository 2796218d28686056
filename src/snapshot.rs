//! The FMU state the host can save, restore and serialize
//! (`fmi2GetFMUstate` .. `fmi2DeSerializeFMUstate`).
//!
//! The serialized form is self-checking so that a buffer from another model,
//! another version or a corrupted file is refused with a message rather than
//! loaded: `magic | format version | GUID | payload (f64, little endian) | CRC-32`.

use crate::state_table::State;
use crate::variables::Values;

const MAGIC: &[u8; 8] = b"SPOOLFMU";
/// 2: the models write their part through `spool_numerics::state_words`.
const FORMAT_VERSION: u32 = 2;

/// Everything an instance needs to continue bit for bit from a point.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub time: f64,
    pub state: State,
    pub values: Values,
    /// The model's own state (continuous states, solver history, held values).
    pub model: Vec<f64>,
}

fn state_code(s: State) -> f64 {
    match s {
        State::Instantiated => 0.0,
        State::InitializationMode => 1.0,
        State::StepComplete => 2.0,
        State::StepFailed => 3.0,
        State::Terminated => 4.0,
        State::Error => 5.0,
    }
}

fn state_from_code(c: f64) -> Option<State> {
    Some(match c {
        0.0 => State::Instantiated,
        1.0 => State::InitializationMode,
        2.0 => State::StepComplete,
        3.0 => State::StepFailed,
        4.0 => State::Terminated,
        5.0 => State::Error,
        _ => return None,
    })
}

impl Snapshot {
    /// Serializes for the model with `guid`.
    pub fn to_bytes(&self, guid: &str) -> Vec<u8> {
        let mut words = vec![self.time, state_code(self.state)];
        words.push(self.values.reals.len() as f64);
        words.extend(&self.values.reals);
        words.push(self.values.integers.len() as f64);
        words.extend(self.values.integers.iter().map(|&i| f64::from(i)));
        words.push(self.values.booleans.len() as f64);
        words.extend(self.values.booleans.iter().map(|&b| f64::from(u8::from(b))));
        words.push(self.model.len() as f64);
        words.extend(&self.model);

        let mut out = Vec::with_capacity(8 + 4 + 4 + guid.len() + 8 + 8 * words.len() + 4);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
        out.extend_from_slice(guid.as_bytes());
        out.extend_from_slice(&(words.len() as u64).to_le_bytes());
        for w in &words {
            out.extend_from_slice(&w.to_le_bytes());
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parses a buffer, checking that it is whole, uncorrupted, of this format
    /// version and of the model with `guid`, and that its value counts match
    /// `shape` (reals, integers, booleans).
    pub fn from_bytes(
        bytes: &[u8],
        guid: &str,
        shape: (usize, usize, usize),
    ) -> Result<Snapshot, String> {
        let fail = |why: &str| Err(format!("serialized FMU state refused: {why}"));
        if bytes.len() < 8 + 4 + 4 + 8 + 4 {
            return fail(&format!(
                "{} bytes is too short to be a Spool FMU state",
                bytes.len()
            ));
        }
        if &bytes[..8] != MAGIC {
            return fail("it does not start with the Spool magic (not a state of a Spool FMU)");
        }
        let (body, crc_bytes) = bytes.split_at(bytes.len() - 4);
        let crc = u32::from_le_bytes(crc_bytes.try_into().map_err(|_| "crc")?);
        if crc32fast::hash(body) != crc {
            return fail("checksum mismatch (the buffer is truncated or corrupted)");
        }
        let mut r = Reader { b: body, at: 8 };
        let version = r.u32()?;
        if version != FORMAT_VERSION {
            return fail(&format!(
                "format version {version}, this FMU reads version {FORMAT_VERSION}"
            ));
        }
        let glen = r.u32()? as usize;
        let g = r.take(glen)?;
        if g != guid.as_bytes() {
            return fail(&format!(
                "it belongs to the model with GUID {}, not {guid}",
                String::from_utf8_lossy(g)
            ));
        }
        let n = r.u64()? as usize;
        if n.checked_mul(8) != Some(body.len() - r.at) {
            return fail("its payload length does not match its size");
        }
        let words: Vec<f64> = (0..n).map(|_| r.f64()).collect::<Result<_, _>>()?;
        let mut w = Words { w: &words, at: 0 };
        let time = w.next()?;
        let state = state_from_code(w.next()?).ok_or("unknown instance state code")?;
        let reals = w.list(shape.0, "Real")?.to_vec();
        let integers = w
            .list(shape.1, "Integer")?
            .iter()
            .map(|&x| x as i32)
            .collect();
        let booleans = w
            .list(shape.2, "Boolean")?
            .iter()
            .map(|&x| x != 0.0)
            .collect();
        let m = w.next()? as usize;
        let model = w.take(m)?.to_vec();
        if w.at != words.len() {
            return fail("trailing data after the model state");
        }
        if !time.is_finite() {
            return fail("its time is not finite");
        }
        Ok(Snapshot {
            time,
            state,
            values: Values {
                reals,
                integers,
                booleans,
            },
            model,
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let end = end.ok_or("serialized FMU state refused: it ends early")?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().map_err(|_| "u32")?,
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| "u64")?,
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| "f64")?,
        ))
    }
}

struct Words<'a> {
    w: &'a [f64],
    at: usize,
}

impl<'a> Words<'a> {
    fn next(&mut self) -> Result<f64, String> {
        Ok(self.take(1)?[0])
    }
    fn take(&mut self, n: usize) -> Result<&'a [f64], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.w.len());
        let end = end.ok_or("serialized FMU state refused: its payload ends early")?;
        let s = &self.w[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn list(&mut self, want: usize, what: &str) -> Result<&'a [f64], String> {
        let n = self.next()?;
        if n != want as f64 {
            return Err(format!(
                "serialized FMU state refused: it holds {n} {what} values, this model has {want}"
            ));
        }
        self.take(want)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot {
        Snapshot {
            time: 1.25,
            state: State::StepComplete,
            values: Values {
                reals: vec![1.0, -2.5, f64::MIN_POSITIVE],
                integers: vec![7],
                booleans: vec![true, false],
            },
            model: vec![3.0, 4.0],
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let s = sample();
        let b = s.to_bytes("{g}");
        assert_eq!(Snapshot::from_bytes(&b, "{g}", (3, 1, 2)).unwrap(), s);
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_refused() {
        let b = sample().to_bytes("{g}");
        for n in 0..b.len() {
            assert!(
                Snapshot::from_bytes(&b[..n], "{g}", (3, 1, 2)).is_err(),
                "len {n}"
            );
        }
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x5a;
            assert!(
                Snapshot::from_bytes(&c, "{g}", (3, 1, 2)).is_err(),
                "byte {i}"
            );
        }
    }

    #[test]
    fn foreign_states_are_refused_with_a_reason() {
        let b = sample().to_bytes("{g}");
        let e = Snapshot::from_bytes(&b, "{other}", (3, 1, 2)).unwrap_err();
        assert!(e.contains("GUID"), "{e}");
        let e = Snapshot::from_bytes(&b, "{g}", (4, 1, 2)).unwrap_err();
        assert!(e.contains("Real"), "{e}");
        let e =
            Snapshot::from_bytes(b"garbage garbage garbage garbage", "{g}", (3, 1, 2)).unwrap_err();
        assert!(e.contains("magic"), "{e}");
    }

    #[test]
    fn random_buffers_never_panic() {
        // A small xorshift generator: deterministic, no dependency.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let good = sample().to_bytes("{g}");
        for round in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let len = (x % 200) as usize;
            let mut buf: Vec<u8> = (0..len).map(|i| (x >> (i % 56)) as u8).collect();
            if round % 2 == 0 && len >= 8 {
                buf[..8].copy_from_slice(MAGIC);
            }
            let _ = Snapshot::from_bytes(&buf, "{g}", (3, 1, 2));
            let mut g = good.clone();
            let i = (x as usize) % g.len();
            g[i] = (x >> 8) as u8;
            let _ = Snapshot::from_bytes(&g, "{g}", (3, 1, 2));
        }
    }
}
