//! What every binary does around its work: logging to stderr (`RUST_LOG`, default `info`),
//! the work run on a thread of rayon's pool, and one clear error line with a failing exit
//! status instead of a panic.

use std::process::ExitCode;

/// Stack of rayon's threads, which run the whole program (the main thread's default size).
const STACK_BYTES: usize = 8 << 20;

/// Runs `run` as a program's body. The body runs on a thread of rayon's pool: a parallel
/// loop started from inside the pool begins on the calling thread at once, while one
/// started from outside waits until a sleeping worker wakes, which costs hundreds of
/// microseconds on virtual machines (as long as a whole operator at training size; see
/// `models/benches/lbs.rs`).
pub fn run_main(run: impl FnOnce() -> anyhow::Result<()> + Send) -> ExitCode {
    ensure_runtime_dir();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = rayon::ThreadPoolBuilder::new().stack_size(STACK_BYTES).build_global() {
        tracing::warn!("rayon's thread pool was already set up ({e}); running with its settings");
    }
    match rayon::scope(|_| run()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Points `XDG_RUNTIME_DIR` at a private folder when it is unset or not a folder: the Vulkan
/// drivers behind wgpu print a warning on every device start without one (four lines on every
/// `--resume`), which says nothing about our work.
fn ensure_runtime_dir() {
    use std::os::unix::fs::PermissionsExt;
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("vinecs-runtime-{user}"));
    let private = std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)));
    if private.is_ok() {
        // SAFETY: called first thing in `run_main`, before this program starts any thread.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

/// The machine's physical memory (`MemTotal` of /proc/meminfo), `None` where that cannot be
/// read: the bound of memory budgets a user gives on the command line.
pub fn physical_memory_bytes() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}
