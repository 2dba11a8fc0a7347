//! Progress that a user sees on a terminal and in a log: an `indicatif` bar when stderr is a
//! terminal, else plain lines on stderr at most every [`PLAIN_EVERY_SECONDS`] (and at the
//! end), so a long run in CI, a pipe or a batch job does not fall silent for minutes.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Seconds between plain progress lines when stderr is not a terminal; the environment
/// variable `SDT_PROGRESS_EVERY` (seconds, 0 for every update) overrides it.
pub(crate) const PLAIN_EVERY_SECONDS: f64 = 10.0;

/// A progress report of `len` units: a bar, or plain lines.
pub(crate) struct Progress {
    bar: ProgressBar,
    plain: Option<Mutex<Plain>>,
}

/// What the plain lines need.
struct Plain {
    prefix: String,
    unit: String,
    len: u64,
    pos: u64,
    message: String,
    start: Instant,
    last: Option<Instant>,
    every: Duration,
}

impl Plain {
    /// Prints a line if `force` or the interval has passed since the last one.
    fn report(&mut self, force: bool) {
        let now = Instant::now();
        if !force && self.last.is_some_and(|t| now - t < self.every) {
            return;
        }
        self.last = Some(now);
        let message = if self.message.is_empty() {
            String::new()
        } else {
            format!(" {}", self.message)
        };
        eprintln!(
            "{}: {}/{} {}{message} [{:.0} s]",
            self.prefix,
            self.pos,
            self.len,
            self.unit,
            (now - self.start).as_secs_f64()
        );
    }
}

/// Every bar on the terminal, each on its own line.
fn terminal_bars() -> &'static indicatif::MultiProgress {
    static BARS: std::sync::OnceLock<indicatif::MultiProgress> = std::sync::OnceLock::new();
    BARS.get_or_init(indicatif::MultiProgress::new)
}

impl Progress {
    /// A report of `len` `unit`s named `prefix`.
    pub(crate) fn new(len: u64, prefix: impl Into<String>, unit: &str) -> Self {
        let prefix = prefix.into();
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(len)
                .with_style(
                    ProgressStyle::with_template(&format!(
                        "{{prefix:>24}} {{bar:30}} {{pos}}/{{len}} {unit} {{msg}} [{{elapsed}}<{{eta}}]"
                    ))
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
                )
                .with_prefix(prefix);
            // Reports that run at once (skills trained side by side) each keep a line.
            let bar = terminal_bars().add(bar);
            return Self { bar, plain: None };
        }
        let every = std::env::var("SDT_PROGRESS_EVERY")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(PLAIN_EVERY_SECONDS);
        Self {
            bar: ProgressBar::hidden(),
            plain: Some(Mutex::new(Plain {
                prefix,
                unit: unit.to_string(),
                len,
                pos: 0,
                message: String::new(),
                start: Instant::now(),
                last: None,
                every: Duration::from_secs_f64(every),
            })),
        }
    }

    fn with_plain(&self, f: impl FnOnce(&mut Plain)) {
        if let Some(p) = &self.plain
            && let Ok(mut p) = p.lock()
        {
            f(&mut p);
        }
    }

    /// Sets the units done.
    pub(crate) fn set_position(&self, pos: u64) {
        self.bar.set_position(pos);
        self.with_plain(|p| {
            p.pos = pos;
            p.report(false);
        });
    }

    /// Adds `n` units done.
    pub(crate) fn inc(&self, n: u64) {
        self.bar.inc(n);
        self.with_plain(|p| {
            p.pos += n;
            p.report(false);
        });
    }

    /// Sets the message shown after the count (shown with the next line in plain mode).
    pub(crate) fn set_message(&self, message: impl Into<String>) {
        let message = message.into();
        self.with_plain(|p| p.message.clone_from(&message));
        self.bar.set_message(message);
    }

    /// Ends the report: the bar disappears; in plain mode a last line says where it ended.
    pub(crate) fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
        self.with_plain(|p| p.report(true));
    }
}
