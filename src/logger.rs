//! Messages to the host's logger, with the FMI log categories a user can
//! switch with `fmi2SetDebugLogging`.

/// Severity, mapped to an `fmi2Status` by the FFI layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// The categories a Spool FMU logs under (declared in `modelDescription.xml`).
pub const CATEGORIES: &[(&str, &str)] = &[
    (
        "logStatusError",
        "errors: calls refused and steps failed, with the reason",
    ),
    ("logStatusWarning", "warnings"),
    (
        "logEvents",
        "model events: stall, smoke limit, saturation, initialization result",
    ),
    ("logAll", "every call and its arguments"),
];

/// Where messages go: the host's callback, wrapped by the FFI layer.
pub type Sink = Box<dyn Fn(Status, &str, &str) + Send>;

pub struct Logger {
    sink: Option<Sink>,
    logging_on: bool,
    /// Enabled categories, by index in [`CATEGORIES`].
    enabled: [bool; 4],
}

impl Logger {
    pub fn new(sink: Option<Sink>, logging_on: bool) -> Logger {
        Logger {
            sink,
            logging_on,
            enabled: [true; 4],
        }
    }

    /// A logger that drops everything (tests, tools).
    pub fn silent() -> Logger {
        Logger::new(None, false)
    }

    /// `fmi2SetDebugLogging`: an empty list switches every category.
    pub fn configure(&mut self, on: bool, categories: &[&str]) -> Result<(), String> {
        let mut enabled = [categories.is_empty(); 4];
        for c in categories {
            let i = CATEGORIES.iter().position(|(n, _)| n == c).ok_or_else(|| {
                let names: Vec<_> = CATEGORIES.iter().map(|(n, _)| *n).collect();
                format!(
                    "unknown log category {c:?}; this FMU has {}",
                    names.join(", ")
                )
            })?;
            enabled[i] = true;
        }
        self.logging_on = on;
        self.enabled = enabled;
        Ok(())
    }

    fn on(&self, category: usize) -> bool {
        self.logging_on && self.enabled[category]
    }

    /// Errors always reach the host, whatever the debug settings.
    pub fn error(&self, msg: &str) {
        if let Some(s) = &self.sink {
            s(Status::Error, CATEGORIES[0].0, msg);
        }
    }

    pub fn warning(&self, msg: &str) {
        if self.on(1)
            && let Some(s) = &self.sink
        {
            s(Status::Warning, CATEGORIES[1].0, msg);
        }
    }

    pub fn event(&self, msg: &str) {
        if self.on(2)
            && let Some(s) = &self.sink
        {
            s(Status::Ok, CATEGORIES[2].0, msg);
        }
    }

    /// Call tracing; `msg` is built only when the category is on.
    pub fn trace(&self, msg: impl FnOnce() -> String) {
        if self.on(3)
            && let Some(s) = &self.sink
        {
            s(Status::Ok, CATEGORIES[3].0, &msg());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    type Captured = Arc<Mutex<Vec<(Status, String, String)>>>;

    fn capture() -> (Logger, Captured) {
        let got = Arc::new(Mutex::new(Vec::new()));
        let g = got.clone();
        let sink: Sink = Box::new(move |s, c, m| {
            g.lock().unwrap().push((s, c.to_string(), m.to_string()));
        });
        (Logger::new(Some(sink), true), got)
    }

    #[test]
    fn categories_filter_debug_messages_but_never_errors() {
        let (mut log, got) = capture();
        log.configure(true, &["logEvents"]).unwrap();
        log.event("e");
        log.warning("w");
        log.trace(|| "t".into());
        log.configure(false, &[]).unwrap();
        log.event("hidden");
        log.error("x");
        let got = got.lock().unwrap();
        let cats: Vec<_> = got.iter().map(|(_, c, m)| format!("{c}:{m}")).collect();
        assert_eq!(cats, ["logEvents:e", "logStatusError:x"]);
    }

    #[test]
    fn unknown_category_is_refused_by_name() {
        let (mut log, _) = capture();
        let e = log.configure(true, &["logNope"]).unwrap_err();
        assert!(e.contains("logNope") && e.contains("logEvents"), "{e}");
    }
}
