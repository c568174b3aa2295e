//! The `ocp` command line. All logic lives in the crates; see `ocp help`.

mod cli;

/// The exit status of a process whose output pipe was closed (128 + SIGPIPE).
const CLOSED_PIPE: i32 = 141;

fn main() {
    // `ocp solve ... | head` closes stdout early; Rust's print macros panic
    // on that, and a reader that stopped reading is not an error to report
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !closed_pipe(info.payload()) {
            default(info);
        }
    }));
    let code =
        std::panic::catch_unwind(|| cli::run(std::env::args().collect())).unwrap_or_else(|e| {
            if closed_pipe(e.as_ref()) {
                CLOSED_PIPE
            } else {
                101
            }
        });
    std::process::exit(code);
}

/// Whether a panic is the print macros' on a closed stdout or stderr.
fn closed_pipe(payload: &(dyn std::any::Any + Send)) -> bool {
    let text = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("");
    text.starts_with("failed printing to std") && text.contains("Broken pipe")
}
