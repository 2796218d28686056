//! The codec of a model's saved state: a flat list of f64 words (what the
//! FMI kit packs into `fmi2SerializeFMUstate`). Every model writes and reads
//! its state through these two, so a flag, a count or an optional value has
//! one encoding, and a damaged buffer is refused with a message that says
//! what was expected where.

/// Appends a saved state's words.
pub struct StateWriter<'a> {
    out: &'a mut Vec<f64>,
}

impl<'a> StateWriter<'a> {
    pub fn new(out: &'a mut Vec<f64>) -> Self {
        StateWriter { out }
    }

    pub fn real(&mut self, x: f64) {
        self.out.push(x);
    }

    pub fn reals(&mut self, xs: &[f64]) {
        self.out.extend_from_slice(xs);
    }

    /// 1 or 0.
    pub fn flag(&mut self, b: bool) {
        self.out.push(f64::from(u8::from(b)));
    }

    /// A count or an index (exact in f64 up to 2^53).
    pub fn whole(&mut self, n: u64) {
        self.out.push(n as f64);
    }

    /// A presence flag, then the value if present.
    pub fn option(&mut self, x: Option<f64>) {
        self.flag(x.is_some());
        if let Some(x) = x {
            self.real(x);
        }
    }

    /// Reserves room for `n` more words (a model that saves often need not
    /// grow the buffer word by word).
    pub fn reserve(&mut self, n: usize) {
        self.out.reserve(n);
    }
}

/// Reads back what a [`StateWriter`] wrote, in the same order.
pub struct StateReader<'a> {
    data: &'a [f64],
    at: usize,
    what: &'a str,
}

impl<'a> StateReader<'a> {
    /// `what` names the state in error messages ("the saved DieselEngine state").
    pub fn new(data: &'a [f64], what: &'a str) -> Self {
        StateReader { data, at: 0, what }
    }

    /// An error about the word at the current position.
    pub fn corrupt(&self, why: impl std::fmt::Display) -> String {
        format!("{} is corrupt at word {}: {why}", self.what, self.at)
    }

    /// The next `n` words, as written.
    pub fn reals(&mut self, n: usize) -> Result<&'a [f64], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len());
        let Some(end) = end else {
            return Err(self.corrupt(format!(
                "{n} more words expected, {} left",
                self.data.len() - self.at
            )));
        };
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }

    /// The next word as `accept` reads it, or an error that says why not
    /// (the position stays on the word).
    fn word<T>(
        &mut self,
        accept: impl FnOnce(f64) -> Option<T>,
        why: impl FnOnce(f64) -> String,
    ) -> Result<T, String> {
        let x = self.reals(1)?[0];
        accept(x).ok_or_else(|| {
            self.at -= 1;
            self.corrupt(why(x))
        })
    }

    /// The next word, which must be finite.
    pub fn real(&mut self) -> Result<f64, String> {
        self.word(
            |x| x.is_finite().then_some(x),
            |x| format!("{x} is not finite"),
        )
    }

    pub fn flag(&mut self) -> Result<bool, String> {
        self.word(
            |x| (x == 0.0 || x == 1.0).then_some(x == 1.0),
            |x| format!("flag {x} is not 0 or 1"),
        )
    }

    /// A whole number in `lo..=hi`.
    pub fn whole(&mut self, lo: u64, hi: u64) -> Result<u64, String> {
        self.word(
            |x| (x.fract() == 0.0 && x >= lo as f64 && x <= hi as f64).then_some(x as u64),
            |x| format!("{x} is not a whole number in {lo}..={hi}"),
        )
    }

    pub fn option(&mut self) -> Result<Option<f64>, String> {
        Ok(if self.flag()? {
            Some(self.real()?)
        } else {
            None
        })
    }

    /// Nothing may be left over: a longer buffer is another model's or
    /// another version's.
    pub fn finish(self) -> Result<(), String> {
        match self.data.len() - self.at {
            0 => Ok(()),
            n => Err(self.corrupt(format!("{n} words left over"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_back_what_was_written_and_names_what_is_wrong() {
        let mut out = Vec::new();
        let mut w = StateWriter::new(&mut out);
        w.real(1.5);
        w.flag(true);
        w.whole(7);
        w.option(None);
        w.option(Some(-2.0));
        w.reals(&[3.0, 4.0]);
        let mut r = StateReader::new(&out, "the saved test state");
        assert_eq!(r.real(), Ok(1.5));
        assert_eq!(r.flag(), Ok(true));
        assert_eq!(r.whole(1, 8), Ok(7));
        assert_eq!(r.option(), Ok(None));
        assert_eq!(r.option(), Ok(Some(-2.0)));
        assert_eq!(r.reals(2), Ok(&[3.0, 4.0][..]));
        r.finish().unwrap();

        let bad = [0.5, 9.0];
        let mut r = StateReader::new(&bad, "the saved test state");
        assert_eq!(
            r.flag(),
            Err("the saved test state is corrupt at word 0: flag 0.5 is not 0 or 1".into())
        );
        let mut r = StateReader::new(&bad[1..], "the saved test state");
        assert!(
            r.whole(1, 8)
                .unwrap_err()
                .contains("9 is not a whole number in 1..=8")
        );
        let mut r = StateReader::new(&bad, "s");
        assert!(
            r.reals(3)
                .unwrap_err()
                .contains("3 more words expected, 2 left")
        );
        let r = StateReader::new(&bad, "s");
        assert!(r.finish().unwrap_err().contains("2 words left over"));
    }
}
