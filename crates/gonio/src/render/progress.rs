//! A progress bar with the time left, on stderr, only on a terminal.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct Progress {
    pub done: Arc<AtomicUsize>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 { format!("{}h{:02}m", s / 3600, s / 60 % 60) } else if s >= 60 { format!("{}m{:02}s", s / 60, s % 60) } else { format!("{s}s") }
}

impl Progress {
    /// `enabled`: the caller wants it; it is shown only if stderr is a terminal.
    pub fn start(total: usize, enabled: bool) -> Progress {
        let done = Arc::new(AtomicUsize::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = (enabled && std::io::stderr().is_terminal()).then(|| {
            let (done, stop) = (done.clone(), stop.clone());
            std::thread::spawn(move || {
                let t0 = Instant::now();
                let mut shown = false;
                loop {
                    let finished = stop.load(Ordering::Relaxed);
                    let d = done.load(Ordering::Relaxed).min(total);
                    let el = t0.elapsed().as_secs_f64();
                    if el > 0.3 || finished {
                        let frac = d as f64 / total.max(1) as f64;
                        let width = 30;
                        let fill = (frac * width as f64) as usize;
                        let left = if d > 0 { fmt_secs(el / frac - el) } else { "?".into() };
                        let bar: String = "#".repeat(fill) + &"-".repeat(width - fill);
                        let _ = write!(std::io::stderr(), "\rrendering [{bar}] {:5.1}%  {} elapsed, {} left   ", frac * 100.0, fmt_secs(el), left);
                        shown = true;
                    }
                    if finished {
                        if shown {
                            let _ = writeln!(std::io::stderr());
                        }
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
            })
        });
        Progress { done, stop, thread }
    }

    pub fn finish(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
